"""``armik replay``: check a clip against the hardware's limits, then play it on the servos.

``prepare`` does every check before a port is opened (clip file, model, hardware file, the
whole spline against position and velocity limits, ``--time-scale``). ``play`` connects (the
hardware file's port, ``--port``, or a simulated bus), soft-moves from the present pose to the
first key, streams the plan at the bus's ``stream_hz`` and leaves through the Arm and Stream
context managers, so Ctrl-C, SIGTERM, a bus fault or the end all turn torque off (unless
``--hold``). ``replay_with_view`` plays in a worker thread while the viewer shows the commanded
pose and, as the ghost, the servos' present pose; E in the window is an emergency stop, closing
the window stops the replay.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import armik
from armik.anim.reduce import reduce_recording
from armik.anim.replay import Limits, fit_clip, plan_replay
from armik.anim.spline import Interpolation
from armik.cli.hardware import bus_port, load_config, sigterm_as_interrupt
from armik.control.io import LinkStatus
from armik.errors import ArmikError, BusError, ConfigError, UnknownNameError
from armik.hardware.arm import Arm
from armik.hardware.config import check_against_model
from armik.hardware.config import q_index as servo_q_index
from armik.hardware.link import HardwareLink
from armik.hardware.player import Player, ReplayRecord
from armik.hardware.stream import Stream, StreamState
from armik.model.clipfile import empty_clip, load_clip, save_clip

__all__ = [
    "Prepared",
    "Recording",
    "ReplayRecord",
    "play",
    "prepare",
    "record",
    "replay_limits",
    "replay_with_view",
]


@dataclass(frozen=True)
class Prepared:
    """A clip checked against a hardware file and ready to play."""

    clip_path: Path
    clip: Any
    model: Any
    cfg: Any
    catalog: Any
    limits: Any
    q_index: tuple[int, ...]


def _time_scale(text: str | None) -> tuple[float | None, bool]:
    if text is None:
        return None, False
    if text == "auto":
        return None, True
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and math.isfinite(value)):
        raise ArmikError(f"--time-scale {text!r} must be a positive number or 'auto'")
    return value, False


def replay_limits(model: Any, cfg: Any) -> tuple[Any, list[int]]:
    """Limits per q entry (the model's, narrowed by every servo's; continuous joints have no
    position limit unless a servo drives them) and each servo's q index."""
    lim = model.limits
    lower, upper = lim.lower.copy(), lim.upper.copy()
    lower[lim.wraps], upper[lim.wraps] = -np.inf, np.inf  # continuous joints may turn freely
    velocity = lim.velocity.copy()
    q_index = servo_q_index(cfg, model)
    for s, i in zip(cfg.servos, q_index):
        lower[i] = max(lower[i], s.lower)
        upper[i] = min(upper[i], s.upper)
        velocity[i] = min(velocity[i], s.max_velocity)
    name = cfg.path.name if cfg.path is not None else "hardware file"
    return Limits(lower, upper, velocity, source=f"{name} and model '{model.name}'"), q_index


def prepare(clip_path: Path, hardware: str, *, time_scale: str | None = None, loops: int = 1,
            calibration: bool = True, status: TextIO | None = None) -> Prepared:
    """Every check, before any port is opened; raises a one-line ArmikError."""
    if loops < 1:
        raise ArmikError(f"--loop {loops} must be at least 1")
    scale, auto = _time_scale(time_scale)
    cfg, catalog = load_config(hardware, calibration=calibration)
    clip = load_clip(clip_path)
    if cfg.bus.model != clip.model:
        raise ConfigError(f"the clip is for model '{clip.model}' but {cfg.path} drives "
                          f"'{cfg.bus.model}'", path=clip_path, field="model",
                          hint="replay it on hardware for that model")
    if len(clip.keys) < 2:
        raise ArmikError(f"{clip_path}: a replay needs at least two keys")
    model = armik.load_model(clip.model)
    check_against_model(cfg, model.joints)
    limits, q_index = replay_limits(model, cfg)
    fitted = fit_clip(clip, limits, scale, auto=auto)
    if auto or scale:
        print(f"armik: playing {Path(clip_path).name} over {fitted.duration:.2f} s",
              file=status if status is not None else sys.stderr)
    return Prepared(Path(clip_path), fitted, model, cfg, catalog, limits, tuple(q_index))


def play(prep: Prepared, *, port: str | None = None, loops: int = 1, return_home: bool = False,
         hold: bool = False, status: TextIO | None = None, clock: Any = time.monotonic,
         sleep: Any = time.sleep, on_pose: Any = None, on_link: Any = None,
         stop: threading.Event | None = None, retries: int = 2, remote: str | None = None,
         remote_name: str | None = None, remote_config: Any = None,
         on_plan: Any = None) -> ReplayRecord:
    """Connect and play ``prep`` (on the arm served at ``remote`` if given: see
    :mod:`armik.net.remote_replay`); ``on_pose(q)`` sees every command, ``on_link(link)`` the
    HardwareLink once connected, ``stop`` ends the replay early (torque goes off as usual).
    ``retries`` bounds the retries after a timeout or corrupt packet; a servo is declared lost
    after max(3, retries + 1) failed cycles in a row (as ``armik mirror --retries``). The
    playback itself is :class:`armik.hardware.player.Player`."""
    out = status if status is not None else sys.stderr
    if remote:
        from armik.net.remote_replay import play_remote

        if port:
            raise ArmikError("--port is the server's when --remote is given; drop --port")
        with sigterm_as_interrupt():
            return play_remote(prep, remote, name=remote_name, config=remote_config,
                               loops=loops, return_home=return_home, hold=hold, status=out,
                               stop=stop, on_pose=on_pose, on_link=on_link, on_plan=on_plan)
    clip, model, cfg = prep.clip, prep.model, prep.cfg
    with sigterm_as_interrupt(), bus_port(cfg, port) as chosen:
        with Arm(cfg, prep.catalog, port=chosen, hold=hold, retries=retries) as arm, \
                Stream(arm, lost_after=max(3, retries + 1)) as stream:
            player = Player(stream, prep.q_index, name=prep.clip_path.name, out=out,
                            clock=clock, sleep=sleep, on_pose=on_pose, stop=stop)
            present = player.present()
            if on_link is not None:
                on_link(HardwareLink(stream, list(prep.q_index), model.dof))
            q_now = clip.values[0].copy()
            q_now[list(prep.q_index)] = present
            home = model.rest_pose() if return_home else None
            plan = plan_replay(clip, q_now, prep.limits.velocity, loops=loops, home=home)
            if on_plan is not None:
                on_plan(plan)  # before the first command (the view times the props by it)
            return player.play(plan)


def replay_with_view(prep: Prepared, *, max_frames: int | None = None,
                     **play_kw: Any) -> ReplayRecord:
    """``play`` in a worker thread; the viewer (main thread) shows what is sent and what the
    servos report. Ends when the replay ends or the window closes."""
    from armik.viewer.app import run_viewer

    shown = _ReplayView(prep.model, prep.clip)
    stop = threading.Event()
    result: dict[str, Any] = {}

    def worker() -> None:
        try:
            result["rec"] = play(prep, stop=stop, on_pose=shown.set_pose,
                                 on_link=shown.set_link, on_plan=shown.set_plan, **play_kw)
        except BaseException as err:  # handed to the main thread below
            result["err"] = err
        finally:
            shown.done = True

    thread = threading.Thread(target=worker, name="armik-replay", daemon=True)
    thread.start()
    try:
        with sigterm_as_interrupt():
            run_viewer([prep.model], link=shown, extensions=[shown], max_frames=max_frames)
    finally:
        stop.set()
        thread.join(timeout=30.0)
    if "err" in result:
        raise result["err"]
    if "rec" not in result:
        raise ArmikError("the replay thread did not finish; check the servos")
    rec: ReplayRecord = result["rec"]
    return rec


class _ReplayView:
    """Both the viewer's link (read-only: the viewer never commands the arm; E and T act) and
    its extension (the model drawn at the commanded pose, the HUD saying so)."""

    def __init__(self, model: Any = None, clip: Any = None) -> None:
        self._lock = threading.Lock()
        self._q: np.ndarray | None = None
        self._link: Any = None
        self.done = False
        self.clip = clip
        self._props: Any = None
        if model is not None and clip is not None and clip.props:
            from armik.viewer.props import PropScene

            self._props = PropScene(model, clip)
        self._plan: Any = None
        self.plan_time: float | None = None  # [s] since the first command, by the viewer's dt

    def set_plan(self, plan: Any) -> None:
        with self._lock:
            self._plan = plan

    def clip_time(self) -> float:
        """The clip time [s] the replay is at (for the props): the plan time inside a clip
        segment; the clip's start before it and between loops, its end after it."""
        plan, t = self._plan, self.plan_time
        clip = self.clip
        if clip is None or plan is None or t is None:
            return 0.0 if clip is None else float(clip.start)
        seg = plan.segment_at(t)
        if seg.label == "clip" or seg.label.startswith("loop"):
            return float(min(t - seg.start + seg.offset, clip.end))
        return float(clip.end if seg.label == "return home" else clip.start)

    # --- called from the replay thread
    def set_pose(self, q: np.ndarray) -> None:
        with self._lock:
            self._q = np.array(q, dtype=np.float64)

    def set_link(self, link: Any) -> None:
        self._link = link

    # --- ArmLink for the viewer
    def send(self, q: np.ndarray) -> None:
        return None  # the replay commands the arm, not the viewer's pose

    def read(self) -> np.ndarray | None:
        return None if self._link is None else self._link.read()

    def status(self) -> Any:
        if self._link is None:
            return LinkStatus(False, False, False, 0.0, 0.0, message="connecting")
        return self._link.status()

    def set_torque(self, on: bool) -> None:
        if self._link is not None:
            self._link.set_torque(on)

    def emergency_stop(self) -> None:
        if self._link is not None:
            self._link.emergency_stop()

    def set_follow(self, on: bool) -> None:
        return None

    # --- ViewerExtension
    def on_action(self, action: Any, ctx: Any) -> bool:
        from armik.viewer.input import Action

        if action is Action.EMERGENCY_STOP:
            self.emergency_stop()
            ctx.notify("emergency stop: torque off")
            return True
        return False

    def update(self, dt: float, ctx: Any) -> None:
        with self._lock:
            q = self._q
        if q is not None:
            ctx.session.set_q(q, record=False)
            self.plan_time = 0.0 if self.plan_time is None else self.plan_time + dt
        if self.done:
            ctx.quit_requested = True

    def draw_scene(self, ctx: Any) -> None:
        if self._props is None or getattr(ctx, "renderer", None) is None:
            return
        scene = self._props
        ctx.renderer.draw_model(scene.links, scene.poses(self.clip_time(), ctx.session.poses()))

    def draw_ui(self, ctx: Any) -> None:
        return None

    def hud_lines(self, ctx: Any) -> list[str]:
        return ["replay: model = commanded pose, ghost = servos (E: emergency stop)"]

    def help_lines(self) -> list[tuple[str, str]]:
        return []

    def on_model_changed(self, ctx: Any) -> None:
        return None


# --------------------------------------------------------------------------- record


@dataclass
class Recording:
    """A recording: ``times`` (N,) [s] from its start, ``poses`` (N, dof), and the clip."""

    times: np.ndarray
    poses: np.ndarray
    clip: Any


#: How long a recording (``armik record``, ``armik teleop --record``) waits at the stop for the
#: pose that ends it, read by a stream cycle after the stop [s]: a busy host's stream may be
#: cycles late, or riding out a burst of timeouts (1 s was not enough beside two CPU hogs).
LAST_POSE_WAIT_S = 3.0


def record(hardware: str, output: Path, *, port: str | None = None, seconds: float | None = None,
           tol_deg: float = 0.5, tol_m: float = 0.0005, interpolation: str = "monotone",
           name: str = "", calibration: bool = True, status: TextIO | None = None,
           clock: Any = time.monotonic, sleep: Any = time.sleep,
           stop: threading.Event | None = None, retries: int = 2) -> Recording:
    """Torque off, read the present pose at the stream rate while the arm is moved by hand,
    until ``seconds`` pass or Ctrl-C; reduce to keyframes within the tolerances; save.
    ``retries`` bounds the retries after a timeout or corrupt packet; a servo is declared lost
    after max(3, retries + 1) failed cycles in a row (as in ``play`` and ``armik mirror``)."""
    known = [m.value for m in Interpolation]
    if interpolation not in known:
        raise UnknownNameError("interpolation", interpolation, known, field="--interpolation")
    if seconds is not None and not seconds > 0:
        raise ArmikError(f"--seconds {seconds} must be > 0")
    if not (tol_deg > 0 and tol_m > 0):
        raise ArmikError("--tol-deg and --tol-mm must be > 0")
    out = status if status is not None else sys.stderr
    cfg, catalog = load_config(hardware, calibration=calibration)
    model = armik.load_model(cfg.bus.model)
    q_index = servo_q_index(cfg, model)
    template = empty_clip(model, name or output.stem, Interpolation(interpolation))
    tol = np.array([tol_m if j.kind.is_length(k) else math.radians(tol_deg)
                    for j in template.joints for k in range(j.nq)])
    period = 1.0 / cfg.bus.stream_hz
    times: list[float] = []
    poses: list[np.ndarray] = []
    base = model.rest_pose()
    with sigterm_as_interrupt(), bus_port(cfg, port) as chosen:
        with Arm(cfg, catalog, port=chosen, retries=retries) as arm, \
                Stream(arm, torque=False, lost_after=max(3, retries + 1)) as stream:
            print("recording: move the arm by hand (torque is off); Ctrl-C ends"
                  + (f", or after {seconds:g} s" if seconds else ""), file=out, flush=True)
            t0 = next_t = clock()

            def take() -> None:  # the latest pose at the time it was read (stream clock), once
                stamped = stream.present_stamped()
                if stamped is not None and (not times or stamped[0] > times[-1]):
                    q = base.copy()
                    q[q_index] = stamped[1]
                    times.append(stamped[0])
                    poses.append(q)

            try:
                while seconds is None or clock() - t0 < seconds:
                    if stop is not None and stop.is_set():
                        break
                    if stream.state is StreamState.STOPPED:
                        raise BusError(stream.message)
                    take()
                    next_t += period
                    sleep(max(0.0, next_t - clock()))
            except KeyboardInterrupt:
                pass  # Ctrl-C ends the recording; what was read is kept
            # it ends where the arm stands at the stop: one more pose, read after it
            end = stream.clock()
            deadline = time.monotonic() + LAST_POSE_WAIT_S
            try:
                while time.monotonic() < deadline and stream.state is not StreamState.STOPPED:
                    stamped = stream.present_stamped()
                    if stamped is not None and stamped[0] > end:
                        break
                    time.sleep(period / 4)
            except KeyboardInterrupt:
                pass  # a second Ctrl-C: save what was read now
            if stream.state is StreamState.STOPPED:
                raise BusError(stream.message)  # a lost servo ended it: that is the news
            take()
    if len(times) < 2:
        raise ArmikError("nothing recorded: no pose was read from the servos")
    T, Q = np.array(times) - times[0], np.array(poses)
    clip = reduce_recording(template, T, Q, tol=tol)
    save_clip(clip, output)
    print(f"recorded {len(T)} poses over {T[-1]:.2f} s -> {len(clip.keys)} keys "
          f"(within {tol_deg:g} deg / {tol_m * 1000:g} mm) in {output}", file=out, flush=True)
    return Recording(T, Q, clip)

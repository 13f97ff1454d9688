"""``armik teleop --follower F2 [--leader F1] [--record CLIP] [--no-view]``: a leader arm moved by
hand drives a follower arm.

Two arms: the leader (torque off, its pose read at the stream rate, never written to) and the
follower (driven through its safety gate: limits, velocity caps, soft start; torque off on exit,
Ctrl-C and SIGTERM unless --hold). The per-joint mapping (direction, scale, offset) is the
follower file's ``[teleop]`` table (see :mod:`armik.hardware.teleop`), read here, on the
computer that runs teleop. A bus whose file has no port, and no ``--leader-port`` /
``--follower-port``, is simulated in a process of its own. ``--record CLIP`` saves the
follower's measured motion as a clip that ``armik replay`` plays.

Either arm may be served on another computer (``armik serve``): ``--follower-remote ENDPOINT``
drives a served follower as one commanding client (its server applies every safety rule: limits,
velocity caps, soft start, the deadline hold and the watchdog's torque off); the follower file
given here still supplies the mapping and the model, and the served joints must be its servos'.
``--leader-remote ENDPOINT`` reads a served leader, which must be served ``--read-only``: then no
client at all can switch its torque on while it is moved by hand (checked at connect, refused
otherwise).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from armik.cli.hardware import (
    add_calibration_arg,
    add_retries_arg,
    bus_port,
    load_config,
    responsive_threads,
    sigterm_as_interrupt,
)
from armik.cli.helptext import add_command
from armik.errors import ArmikError, BusError, ConfigError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``teleop`` command to the subparsers ``sub``."""
    p = add_command(
        sub, "teleop", help="a leader arm moved by hand drives a follower arm",
        description="Leader-follower teleoperation on two buses. The leader's torque stays off "
        "and its pose is read at the stream rate; the follower follows through its safety gate "
        "(limits, velocity caps, soft start), with the per-joint mapping of the follower file's "
        "[teleop] table. Without a port (and with an empty one in a file) that bus is simulated "
        "in a process of its own. Torque goes off on exit and Ctrl-C unless --hold. Either arm "
        "can be served by 'armik serve' on another computer: --follower-remote ENDPOINT (its "
        "server applies the limits, caps, soft start, hold and watchdog; --follower still "
        "gives the mapping), --leader-remote ENDPOINT (served --read-only, else refused).",
        example=["armik teleop --follower koch_follower --no-view --seconds 5",
                 "armik teleop --leader koch_leader --follower koch_follower "
                 "--leader-port /dev/ttyACM1 --follower-port /dev/ttyACM0 --record take1.toml",
                 "armik teleop --follower koch_follower --leader-port /dev/ttyACM1 "
                 "--follower-remote tcp/192.168.1.20:7447 --follower-remote-config laptop.json5"])
    p.add_argument("--follower", required=True, metavar="F2",
                   help="the follower's hardware file or name (its [teleop] table maps joints)")
    p.add_argument("--leader", metavar="F1",
                   help="the leader's hardware file or name (default: the follower file's "
                   "teleop.leader)")
    p.add_argument("--leader-port", help="the leader's serial port (default: its file's, or a "
                   "simulated bus)")
    p.add_argument("--follower-port", help="the follower's serial port (default: its file's, "
                   "or a simulated bus)")
    p.add_argument("--follower-remote", metavar="ENDPOINT",
                   help="drive a follower served by 'armik serve' there (its safety rules "
                   "apply there; --follower still gives the mapping)")
    p.add_argument("--leader-remote", metavar="ENDPOINT",
                   help="read a leader served by 'armik serve --read-only' there")
    for side in ("follower", "leader"):
        p.add_argument(f"--{side}-remote-name", metavar="NAME",
                       help=f"with --{side}-remote: the served arm's name (default: the only "
                       "one)")
        p.add_argument(f"--{side}-remote-config", type=Path, metavar="FILE",
                       help=f"with --{side}-remote: a Zenoh JSON5 configuration (TLS, "
                       "user/password)")
    p.add_argument("--record", type=Path, metavar="CLIP",
                   help="save the follower's motion as a clip (.toml) for 'armik replay'")
    p.add_argument("--tol-deg", type=float, default=0.5,
                   help="with --record: keyframe tolerance for revolute joints [deg] (0.5)")
    p.add_argument("--hold", action="store_true",
                   help="keep the follower's torque on at exit")
    p.add_argument("--no-view", action="store_true",
                   help="no window: follow until --seconds or Ctrl-C, printing the status")
    p.add_argument("--seconds", type=float, help="stop after this long")
    add_calibration_arg(p)
    add_retries_arg(p, stream=True)
    p.add_argument("--max-frames", type=int, default=None, help=argparse.SUPPRESS)  # tests
    p.set_defaults(func=run_teleop)


def run_teleop(args: argparse.Namespace) -> int:
    """``armik teleop``: returns the exit status (errors are ArmikErrors: one line, exit 2)."""
    import armik
    from armik.hardware.config import check_against_model
    from armik.hardware.teleop import check_leader_kinds, read_teleop_map

    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        raise ConfigError(f"must be > 0, got {args.seconds:g}", field="--seconds")
    if not (math.isfinite(args.tol_deg) and args.tol_deg > 0):
        raise ConfigError(f"must be > 0, got {args.tol_deg:g}", field="--tol-deg")
    for side in ("leader", "follower"):
        remote = getattr(args, f"{side}_remote")
        if remote is None:
            for opt in ("name", "config"):
                if getattr(args, f"{side}_remote_{opt}") is not None:
                    raise ConfigError(f"needs --{side}-remote ENDPOINT",
                                      field=f"--{side}-remote-{opt}")
            continue
        if getattr(args, f"{side}_port"):
            raise ConfigError(f"the {side}'s port is its server's when --{side}-remote is "
                              "given", field=f"--{side}-port", hint=f"drop --{side}-port")
        from armik.net.session import parse_endpoint

        parse_endpoint(remote, f"--{side}-remote")
    calibration = not args.no_calibration
    fcfg, catalog = load_config(args.follower, calibration=calibration)
    teleop_map = read_teleop_map(fcfg)
    leader_name = args.leader or teleop_map.leader
    if not leader_name:
        raise ConfigError("no leader: pass --leader F1, or set leader = \"...\" in the "
                          "follower file's [teleop] table", path=fcfg.path, field="teleop.leader")
    lcfg, _ = load_config(leader_name, calibration=calibration)
    fmodel = armik.load_model(fcfg.bus.model)
    lmodel = armik.load_model(lcfg.bus.model)
    check_against_model(fcfg, fmodel.joints)
    check_against_model(lcfg, lmodel.joints)
    check_leader_kinds(teleop_map, fcfg, lcfg)
    mapping = teleop_map.bind(lmodel, fcfg.path)
    if args.record is not None and args.record.suffix != ".toml":
        raise ConfigError(f"a clip is a .toml file, got {args.record}", field="--record")
    session = TeleopSession(args, fcfg, lcfg, catalog, fmodel, lmodel, mapping)
    recorded = session.run()
    if args.record is not None:
        _save(args, fmodel, recorded)
    return 0


class LocalEnd:
    """One arm on a bus of this computer: its Stream and a HardwareLink (model poses)."""

    def __init__(self, role: str, stream: Any, link: Any) -> None:
        self.role, self.stream, self.link = role, stream, link
        self.period = float(stream.period)
        self.sink = stream.command

    def check(self) -> None:
        """BusError (one line) once the stream has stopped for good."""
        from armik.hardware.stream import StreamState

        if self.stream.state is StreamState.STOPPED:
            raise BusError(f"{self.role}: {self.stream.message}")

    def cycles(self) -> int:
        """Stream cycles so far."""
        return int(self.stream.stats().cycles)

    def rate_hz(self) -> float:
        """The measured stream rate [Hz]."""
        return float(self.stream.stats().rate_hz)

    def torque_on(self) -> bool:
        """Whether the arm's torque is on."""
        return bool(self.stream.arm.torque_on)

    def message(self) -> str:
        """The stream's latest notice ("" if none)."""
        return str(self.stream.message)


class RemoteEnd:
    """One arm served by ``armik serve`` elsewhere: a RemoteArm (servo order: the sink) and a
    RemoteLink (model poses). Every safety rule applies on the server."""

    def __init__(self, role: str, arm: Any, link: Any) -> None:
        self.role, self.arm, self.link = role, arm, link
        self.period = float(arm.period)
        self.sink = arm.send

    def check(self) -> None:
        """BusError (one line) once the server went silent or its stream stopped."""
        why = self.link.failure()
        if why:
            raise BusError(f"{self.role}: {why}")

    def cycles(self) -> int:
        """States received so far: the server publishes one each stream cycle."""
        st = self.arm.state()
        return 0 if st is None else int(st.seq)

    def rate_hz(self) -> float:
        """The served stream's rate [Hz] (NaN before its first state)."""
        st = self.arm.state()
        return math.nan if st is None else float(st.rate_hz)

    def torque_on(self) -> bool:
        """Whether the served arm's torque is on (its latest state)."""
        st = self.arm.state()
        return st is not None and st.torque_on

    def message(self) -> str:
        """The client's or the server's latest notice ("" if none)."""
        st = self.arm.state()
        return self.arm.notice or ("" if st is None else st.message)


class TeleopSession:
    """Both arms connected and streaming for the length of :meth:`run`."""

    def __init__(self, args: argparse.Namespace, fcfg: Any, lcfg: Any, catalog: Any,
                 fmodel: Any, lmodel: Any, mapping: Any) -> None:
        self.args = args
        self.fcfg, self.lcfg, self.catalog = fcfg, lcfg, catalog
        self.fmodel, self.lmodel = fmodel, lmodel
        self.mapping = mapping
        self.times: list[float] = []
        self.poses: list[np.ndarray] = []
        self._every = 0.9 / fcfg.bus.stream_hz  # record about one pose a stream cycle [s]

    def run(self) -> tuple[list[float], list[np.ndarray]]:
        """Connect both arms, stream until --seconds, Ctrl-C, SIGTERM or a lost bus (or
        server); returns the follower's measured model poses with their times [s] (for
        --record)."""
        from armik.hardware.teleop import Teleop

        a = self.args
        with sigterm_as_interrupt(), responsive_threads(), contextlib.ExitStack() as stack:
            leader = self._open("leader", stack, self.lcfg, self.lmodel)
            follower = self._open("follower", stack, self.fcfg, self.fmodel)
            teleop = Teleop(leader.link, follower.sink, self.mapping)
            if isinstance(follower, RemoteEnd):
                self._remote_torque_on(follower, teleop)
            if a.no_view:
                self._headless(teleop, leader, follower)
            else:
                self._view(teleop, follower)
        return self.times, self.poses

    def _open(self, role: str, stack: contextlib.ExitStack, cfg: Any, model: Any
              ) -> LocalEnd | RemoteEnd:
        """The ``role`` arm, local (a bus, an Arm, a started Stream: torque off for the
        leader) or remote; undone by ``stack``."""
        from armik.hardware.config import q_index

        a = self.args
        endpoint = getattr(a, f"{role}_remote")
        if endpoint is not None:
            return self._open_remote(role, stack, endpoint, cfg, model)
        from armik.hardware.arm import Arm
        from armik.hardware.link import HardwareLink
        from armik.hardware.stream import Stream

        leader = role == "leader"
        port = stack.enter_context(bus_port(cfg, getattr(a, f"{role}_port")))
        arm = Arm(cfg, self.catalog, port=port, hold=a.hold and not leader, retries=a.retries)
        stack.enter_context(arm)
        lost = max(3, a.retries + 1)
        # the leader is only read: torque off, and it stays off (nothing asks for it)
        stream = (Stream(arm, torque=False, lost_after=lost) if leader
                  else Stream(arm, lost_after=lost, reconnect=not a.no_view))
        stack.callback(stream.stop)
        stream.start()
        return LocalEnd(role, stream, HardwareLink(stream, q_index(cfg, model), model.dof))

    def _open_remote(self, role: str, stack: contextlib.ExitStack, endpoint: str, cfg: Any,
                     model: Any) -> RemoteEnd:
        """Connect to the arm served at ``endpoint``: its joints must be ``cfg``'s servos in
        file order; a leader must be served read-only; a follower's lease is taken (teleop
        commands it, so an arm another client commands is refused)."""
        from armik.hardware.config import q_index
        from armik.net.client import RemoteArm, RemoteLink

        a = self.args
        opt = f"--{role}-remote"
        arm = RemoteArm(endpoint, name=getattr(a, f"{role}_remote_name"),
                        config=getattr(a, f"{role}_remote_config"), option=opt)
        arm.open()
        stack.callback(lambda: arm.close(torque_off=not a.hold))
        joints = tuple(s.joint for s in cfg.servos)
        if arm.joints != joints:
            raise ConfigError(
                f"the arm served at {endpoint} has joints {', '.join(arm.joints)[:200]}, not "
                f"{', '.join(joints)} as in {cfg.path.name if cfg.path else 'the ' + role}",
                field=opt, hint=f"pass --{role} with the hardware file the server uses")
        if role == "leader":
            if not arm.info.get("read_only"):
                raise ConfigError(
                    f"the leader served at {endpoint} accepts goals and torque requests",
                    field=opt, hint="a leader's torque must stay off: serve it with 'armik "
                    f"serve --hardware {cfg.path.stem if cfg.path else 'F1'} --read-only'")
        else:
            if arm.info.get("read_only"):
                raise ConfigError(f"the follower served at {endpoint} is read-only", field=opt,
                                  hint="serve the follower without --read-only")
            why = arm.take_lease()
            if why:
                raise BusError(f"follower at {endpoint}: {why[0].lower() + why[1:]}")
        arm.wait_present()
        return RemoteEnd(role, arm, RemoteLink(arm, q_index(cfg, model), model.dof))

    def _remote_torque_on(self, follower: RemoteEnd, teleop: Any) -> None:
        """Torque on the served follower: the first mapped leader pose as its goal when the
        leader has been read (the server soft-starts from where the servos stand)."""
        deadline = time.monotonic() + 2.0
        while teleop.step(0.0) is None and time.monotonic() < deadline:
            time.sleep(follower.period / 2)
        out = follower.arm.control("torque", on=True)
        if not out.get("ok"):
            raise BusError(f"follower at {follower.arm.endpoint}: torque on refused: "
                           f"{str(out.get('message', ''))[:200]}")
        follower.arm.wait_torque(True, timeout_s=30.0)

    def _sample(self, flink: Any, force: bool = False) -> None:
        """Keep the follower's latest measured pose, stamped when it was read (not now: on a
        busy host a pose read cycles ago, stamped now, is a step no servo made), about one a
        stream cycle (every one with ``force``), each measurement once."""
        if self.args.record is None:
            return
        stamped = flink.read_stamped()
        if stamped is None:
            return
        t, q = stamped
        if self.times and (t <= self.times[-1] or (not force and t - self.times[-1] < self._every)):
            return
        self.times.append(t)
        self.poses.append(q)

    def _headless(self, teleop: Any, leader: Any, follower: Any) -> None:
        from armik.hardware.teleop import STEPS_PER_CYCLE

        a = self.args
        period = follower.period / STEPS_PER_CYCLE
        t0 = next_t = time.monotonic()
        last_print = -math.inf
        print("teleop: move the leader by hand; Ctrl-C stops (the follower's torque goes off)",
              flush=True)
        try:
            while a.seconds is None or time.monotonic() - t0 < a.seconds:
                leader.check()
                follower.check()
                now = time.monotonic()
                teleop.step(now - t0)
                self._sample(follower.link)
                if now - last_print > 1.0:
                    last_print = now
                    self._print_status(leader, follower)
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))
        except KeyboardInterrupt:
            if a.record is None:
                raise
            self._last_sample(follower)
        self._print_status(leader, follower)

    def _last_sample(self, follower: Any) -> None:
        """The recording ends where the follower stands when the user stops: one more pose,
        measured by a stream cycle that began after the stop (waits at most
        :data:`~armik.cli.replay.LAST_POSE_WAIT_S`; a served follower's cycles are its states:
        beside two CPU hogs its stream once published nothing for the 0.5 s this waited, and
        the take ended a cycle before the follower stood still)."""
        from armik.cli.replay import LAST_POSE_WAIT_S

        start = follower.cycles()
        deadline = time.monotonic() + LAST_POSE_WAIT_S
        while follower.cycles() < start + 2 and time.monotonic() < deadline:
            time.sleep(follower.period / 2)
        self._sample(follower.link, force=True)

    @staticmethod
    def _print_status(leader: Any, follower: Any) -> None:
        print(f"leader {leader.rate_hz():.0f} Hz  follower {follower.rate_hz():.0f} Hz  torque "
              f"{'on' if follower.torque_on() else 'off'}  {follower.message()}", flush=True)

    def _view(self, teleop: Any, follower: Any) -> None:
        """The window: the follower's measured pose, the leader's (mapped) as the ghost. A pump
        thread steps the teleop at the stream rate, whatever the frame rate."""
        from armik.cli.hardware import MIRROR_MAX_FPS, _preload_viewer
        from armik.cli.quit_signals import quit_on_signals
        from armik.cli.teleop_view import TeleopExtension, TeleopLink
        from armik.hardware.teleop import STEPS_PER_CYCLE
        from armik.viewer.app import run_viewer

        _preload_viewer()
        stop = threading.Event()
        t0 = time.monotonic()
        flink = follower.link

        def pump() -> None:
            next_t = time.monotonic()
            while not stop.is_set():
                t = time.monotonic() - t0
                teleop.step(t)
                self._sample(flink)
                next_t += follower.period / STEPS_PER_CYCLE
                stop.wait(max(0.0, next_t - time.monotonic()))

        f_index = flink.q_index

        def leader_pose() -> np.ndarray | None:
            q_follower, goal = flink.read(), teleop.last
            if q_follower is None or goal is None:
                return None
            q = q_follower.copy()
            q[f_index] = goal
            return q

        ext = TeleopExtension(TeleopLink(flink), leader_pose)
        thread = threading.Thread(target=pump, name="armik-teleop", daemon=True)
        closed = False  # the window closed by itself (or at a first signal's next frame)
        try:
            with quit_on_signals() as quit_ext:
                thread.start()
                try:
                    run_viewer([self.fmodel], link=ext.link, extensions=(quit_ext, ext),
                               max_frames=self.args.max_frames, max_fps=MIRROR_MAX_FPS)
                    closed = True
                finally:
                    stop.set()
                    thread.join(timeout=5.0)
        except KeyboardInterrupt:
            if self.args.record is None or not closed:
                raise  # nothing to save, or a second signal: stop at once
        if self.args.record is not None:
            self._last_sample(follower)


def _save(args: argparse.Namespace, model: Any, recorded: tuple[list[float], list[np.ndarray]]
          ) -> None:
    from armik.anim.reduce import reduce_recording
    from armik.anim.spline import Interpolation
    from armik.core.spec import JointKind
    from armik.model.clipfile import empty_clip, save_clip

    times, poses = recorded
    if len(times) < 2:
        raise ArmikError("nothing recorded: no pose was read from the follower")
    template = empty_clip(model, args.record.stem, Interpolation("monotone"))
    tol = np.array([0.0005 if j.kind is JointKind.PRISMATIC else math.radians(args.tol_deg)
                    for j in template.joints for _ in range(j.nq)])
    T, Q = np.array(times) - times[0], np.array(poses)
    clip = reduce_recording(template, T, Q, tol=tol)
    save_clip(clip, args.record)
    print(f"recorded {len(T)} poses over {T[-1]:.2f} s -> {len(clip.keys)} keys in "
          f"{args.record}", file=sys.stderr, flush=True)

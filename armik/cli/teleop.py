"""``armik teleop --follower F2 [--leader F1] [--record CLIP] [--no-view]``: a leader arm moved by
hand drives a follower arm.

Two buses: the leader's (torque off, its pose read at the stream rate, never written to) and the
follower's (driven through its safety gate: limits, velocity caps, soft start; torque off on exit,
Ctrl-C and SIGTERM unless --hold). The per-joint mapping (direction, scale, offset) is the
follower file's ``[teleop]`` table (see :mod:`armik.hardware.teleop`). A bus whose file has no
port, and no ``--leader-port`` / ``--follower-port``, is simulated in a process of its own.
``--record CLIP`` saves the follower's measured motion as a clip that ``armik replay`` plays.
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
        "in a process of its own. Torque goes off on exit and Ctrl-C unless --hold.",
        example=["armik teleop --follower koch_follower --no-view --seconds 5",
                 "armik teleop --leader koch_leader --follower koch_follower "
                 "--leader-port /dev/ttyACM1 --follower-port /dev/ttyACM0 --record take1.toml"])
    p.add_argument("--follower", required=True, metavar="F2",
                   help="the follower's hardware file or name (its [teleop] table maps joints)")
    p.add_argument("--leader", metavar="F1",
                   help="the leader's hardware file or name (default: the follower file's "
                   "teleop.leader)")
    p.add_argument("--leader-port", help="the leader's serial port (default: its file's, or a "
                   "simulated bus)")
    p.add_argument("--follower-port", help="the follower's serial port (default: its file's, "
                   "or a simulated bus)")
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
        """Connect both arms, stream until --seconds, Ctrl-C, SIGTERM or a lost bus; returns
        the follower's measured model poses with their times [s] (for --record)."""
        from armik.hardware.arm import Arm
        from armik.hardware.config import q_index
        from armik.hardware.link import HardwareLink
        from armik.hardware.stream import Stream
        from armik.hardware.teleop import Teleop

        a = self.args
        lost = max(3, a.retries + 1)
        with sigterm_as_interrupt(), responsive_threads(), \
                bus_port(self.lcfg, a.leader_port) as lport, \
                bus_port(self.fcfg, a.follower_port) as fport:
            leader = Arm(self.lcfg, self.catalog, port=lport, retries=a.retries)
            follower = Arm(self.fcfg, self.catalog, port=fport, hold=a.hold, retries=a.retries)
            with leader, follower, contextlib.ExitStack() as stack:
                # the leader is only read: torque off, and it stays off (nothing asks for it)
                lstream = Stream(leader, torque=False, lost_after=lost)
                fstream = Stream(follower, lost_after=lost, reconnect=not a.no_view)
                stack.callback(lstream.stop)
                stack.callback(fstream.stop)
                llink = HardwareLink(lstream, q_index(self.lcfg, self.lmodel), self.lmodel.dof)
                flink = HardwareLink(fstream, q_index(self.fcfg, self.fmodel), self.fmodel.dof)
                teleop = Teleop(llink, fstream.command, self.mapping)
                lstream.start()
                fstream.start()
                if a.no_view:
                    self._headless(teleop, lstream, fstream, flink)
                else:
                    self._view(teleop, fstream, flink)
        return self.times, self.poses

    def _sample(self, t: float, flink: Any, force: bool = False) -> None:
        if self.args.record is None or (
                not force and self.times and t - self.times[-1] < self._every):
            return
        q = flink.read()
        if q is not None:
            self.times.append(t)
            self.poses.append(q)

    def _headless(self, teleop: Any, lstream: Any, fstream: Any, flink: Any) -> None:
        from armik.hardware.stream import StreamState
        from armik.hardware.teleop import STEPS_PER_CYCLE

        a = self.args
        period = fstream.period / STEPS_PER_CYCLE
        t0 = next_t = time.monotonic()
        last_print = -math.inf
        print("teleop: move the leader by hand; Ctrl-C stops (the follower's torque goes off)",
              flush=True)
        try:
            while a.seconds is None or time.monotonic() - t0 < a.seconds:
                for name, stream in (("leader", lstream), ("follower", fstream)):
                    if stream.state is StreamState.STOPPED:
                        raise BusError(f"{name}: {stream.message}")
                now = time.monotonic()
                teleop.step(now - t0)
                self._sample(now - t0, flink)
                if now - last_print > 1.0:
                    last_print = now
                    self._print_status(lstream, fstream)
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))
        except KeyboardInterrupt:
            if a.record is None:
                raise
            self._last_sample(t0, fstream, flink)
        self._print_status(lstream, fstream)

    def _last_sample(self, t0: float, fstream: Any, flink: Any) -> None:
        """The recording ends where the follower stands when the user stops: one more pose,
        measured by a stream cycle that began after the stop (waits at most 0.5 s)."""
        start = fstream.stats().cycles
        deadline = time.monotonic() + 0.5
        while fstream.stats().cycles < start + 2 and time.monotonic() < deadline:
            time.sleep(fstream.period / 2)
        self._sample(time.monotonic() - t0, flink, force=True)

    @staticmethod
    def _print_status(lstream: Any, fstream: Any) -> None:
        ls, fs = lstream.stats(), fstream.stats()
        print(f"leader {ls.rate_hz:.0f} Hz  follower {fs.rate_hz:.0f} Hz  torque "
              f"{'on' if fstream.arm.torque_on else 'off'}  {fstream.message}", flush=True)

    def _view(self, teleop: Any, fstream: Any, flink: Any) -> None:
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

        def pump() -> None:
            next_t = time.monotonic()
            while not stop.is_set():
                t = time.monotonic() - t0
                teleop.step(t)
                self._sample(t, flink)
                next_t += fstream.period / STEPS_PER_CYCLE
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
            self._last_sample(t0, fstream, flink)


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

"""``armik serve``: the bus and the stream on the computer wired to the servos, exposed over
Zenoh (armik's own keys and, unless ``--no-ros``, rmw_zenoh's ROS 2 wire format).

Checks before anything opens: the hardware file and its model, the endpoints, the Zenoh
configuration, and the exposure rule (beyond localhost only with TLS or user/password
authentication, or ``--insecure``). Then the session (a port in use fails here, before the
servos are touched), the bus (a simulated one in its own process without ``--port``), the stream
with torque off, and the server. Ctrl-C or SIGTERM: the server closes, the stream stops, and the
Arm's ``with`` block turns torque off unless ``--hold``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from pathlib import Path

from armik.cli.hardware import (
    add_calibration_arg,
    add_hardware_args,
    add_retries_arg,
    bus_port,
    load_config,
    responsive_threads,
    sigterm_as_interrupt,
)
from armik.cli.helptext import add_command
from armik.errors import BusError, ConfigError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``serve`` to the subparsers ``sub``."""
    p = add_command(
        sub, "serve", help="serve the arm over the network (Zenoh; ROS 2 sees it too)",
        description="""\
Run the bus and the stream here and serve the arm over Zenoh: the measured joint state at the
stream rate; goal poses and timed trajectories from one commanding client at a time (others
observe). Every limit, velocity cap and the soft start apply here; nothing from the network is
trusted. A commanding client silent for longer than --deadline makes the arm hold its pose, and
--watchdog seconds later torque goes off unless --hold. Torque is off until a client switches
it on. Without --port the servos are simulated in a process of their own.

ROS 2 (rmw_zenoh, Jazzy type hashes) sees the arm as the node --ros-node: /joint_states,
/robot_description (the model's URDF) and /joint_command (goals by joint name). Listening beyond
this machine needs --config with TLS or user/password authentication, or --insecure
(docs/network.md).""",
        example=["armik serve --hardware desk_arm --port /dev/ttyUSB0",
                 "armik serve --hardware planar3 --listen tcp/127.0.0.1:7447",
                 "armik serve --hardware desk_arm --listen tls/192.168.1.20:7447 "
                 "--config zenoh_tls.json5"])
    add_hardware_args(p)
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help="Zenoh JSON5 configuration (TLS, user/password); --listen overrides "
                   "its listen endpoints")
    p.add_argument("--insecure", action="store_true",
                   help="allow listening beyond localhost without TLS or authentication")
    p.add_argument("--read-only", action="store_true",
                   help="serve the state only: refuse every goal and torque request")
    p.add_argument("--hold", action="store_true",
                   help="keep torque on when clients go silent and at exit")
    p.add_argument("--name", help="the arm's name on the network (default: the hardware "
                   "file's name)")
    p.add_argument("--deadline", type=float, default=0.5, metavar="S",
                   help="a commanding client silent this long: hold the pose (default 0.5)")
    p.add_argument("--watchdog", type=float, default=2.0, metavar="S",
                   help="then this long without a commanding client: torque off (default 2)")
    p.add_argument("--no-ros", action="store_true", help="do not speak rmw_zenoh's format")
    p.add_argument("--ros-domain", type=int, default=0, metavar="N",
                   help="ROS_DOMAIN_ID (default 0)")
    p.add_argument("--ros-node", default="armik", help="ROS node name (default armik)")
    p.add_argument("--ros-namespace", default="", metavar="NS", help="ROS namespace")
    p.add_argument("--joint-states", default="/joint_states", metavar="TOPIC")
    p.add_argument("--robot-description", default="/robot_description", metavar="TOPIC")
    p.add_argument("--joint-command", default="/joint_command", metavar="TOPIC")
    p.add_argument("--seconds", type=float, help="stop after this long (default: Ctrl-C)")
    add_calibration_arg(p)
    add_retries_arg(p, stream=True)
    p.set_defaults(func=run_serve)


def _name(text: str) -> str:
    ok = bool(text) and len(text) <= 64 and all(c.isalnum() or c in "_-" for c in text)
    if not ok:
        raise ConfigError(f"--name {text!r}: letters, digits, '_' and '-' (at most 64)",
                          field="--name")
    return text


def _checks(args: argparse.Namespace) -> None:
    for opt, value in (("--deadline", args.deadline), ("--watchdog", args.watchdog)):
        if not (math.isfinite(value) and 0.05 <= value <= 3600):
            raise ConfigError(f"{opt} {value:g} s must lie within 0.05..3600", field=opt)
    if not 0 <= args.ros_domain <= 232:
        raise ConfigError(f"--ros-domain {args.ros_domain} must lie within 0..232",
                          field="--ros-domain")
    if args.seconds is not None and not args.seconds > 0:
        raise ConfigError(f"--seconds {args.seconds:g} must be > 0", field="--seconds")


def run_serve(args: argparse.Namespace) -> int:
    """``armik serve``; returns the exit status."""
    import armik
    from armik.hardware.arm import Arm
    from armik.hardware.config import check_against_model
    from armik.hardware.stream import Stream, StreamState
    from armik.net import ros
    from armik.net import session as zs
    from armik.net.rosbridge import RosBridge, RosOptions
    from armik.net.server import ServeOptions, Server
    from armik.net.urdf import model_urdf

    _checks(args)
    cfg, catalog = load_config(args.hardware, calibration=not args.no_calibration)
    model = armik.load_model(cfg.bus.model)
    check_against_model(cfg, model.joints)
    listen = args.listen or [zs.DEFAULT_LISTEN]
    endpoints = [zs.parse_endpoint(e, "--listen") for e in listen]
    zconf = zs.load_config(args.config)
    warning = zs.check_exposure(endpoints, zconf, insecure=args.insecure,
                                config_path=args.config)
    name = _name(args.name or (cfg.path.stem if cfg.path is not None else cfg.bus.model))
    ros_opts = None
    if not args.no_ros:
        try:
            topics = {k: ros.check_topic(getattr(args, k), "--" + k.replace("_", "-"))
                      for k in ("joint_states", "robot_description", "joint_command")}
            node = ros.check_topic(args.ros_node, "--ros-node").strip("/")
            ns = ros.check_topic(args.ros_namespace, "--ros-namespace") \
                if args.ros_namespace else ""
        except ros.WireError as err:
            raise ConfigError(str(err)) from None
        if "/" in node:
            raise ConfigError(f"--ros-node {args.ros_node!r} is a name, not a path",
                              field="--ros-node")
        ros_opts = RosOptions(domain=args.ros_domain, node=node, namespace=ns, **topics)
    joints = [s.joint for s in cfg.servos]
    opts = ServeOptions(name=name, model=cfg.bus.model, deadline_s=args.deadline,
                        watchdog_s=args.watchdog, hold=args.hold, read_only=args.read_only)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    session = zs.open_session(zs.peer_config(zconf, listen=listen, connect=[]))
    with contextlib.ExitStack() as outer:
        outer.callback(session.close)
        with sigterm_as_interrupt(), responsive_threads(), bus_port(cfg, args.port) as port:
            arm = Arm(cfg, catalog, port=port, hold=args.hold, retries=args.retries)
            stream = Stream(arm, torque=False, lost_after=max(3, args.retries + 1),
                            reconnect=True)
            with arm, contextlib.ExitStack() as stack:
                stack.callback(stream.stop)
                stream.start()
                server = Server(stream, joints, opts)
                if ros_opts is not None:
                    bridge = RosBridge(joints, model_urdf(model), ros_opts,
                                       on_command=lambda c, n, p: server.command_by_name(c, n, p),
                                       on_bad=server._bad)
                    bridge.open(session)
                    stack.callback(bridge.close)
                    server.on_state.append(
                        lambda st: bridge.publish(st, stream.present_velocity()))
                server.open(session)
                stack.callback(server.close)
                print(f"serving '{name}' ({len(joints)} joints, {cfg.bus.stream_hz:g} Hz) on "
                      f"{', '.join(listen)}" + (" read-only" if args.read_only else "")
                      + ("" if ros_opts is None else f"; ROS 2 node /{ros_opts.node} on domain "
                         f"{ros_opts.domain}") + "; Ctrl-C stops (torque goes off)", flush=True)
                t_end = None if args.seconds is None else time.monotonic() + args.seconds
                last = 0.0
                while t_end is None or time.monotonic() < t_end:
                    if stream.state is StreamState.STOPPED:
                        raise BusError(stream.message)
                    now = time.monotonic()
                    if now - last >= 1.0:
                        last = now
                        st = stream.stats()
                        holder = server.lease.holder[:8] or "none"
                        print(f"rate {st.rate_hz:.0f} Hz  torque "
                              f"{'on' if arm.torque_on else 'off'}  client {holder}  goals "
                              f"{server.accepted} refused {server.refused} bad {server.bad}  "
                              f"{stream.message}", flush=True)
                    time.sleep(0.05)
    return 0


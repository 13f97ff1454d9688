"""Hardware commands: ``ports``, ``scan``, ``setup-motors``, ``calibrate``, ``mirror``, ``demo``.

The composition root for the hardware bridge: files are loaded and checked here, a simulated bus
is started in its own process when no port is given, and the arm is always used inside its
context manager (torque off on exit, Ctrl-C, SIGTERM or any error, unless ``--hold``).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from armik import data
from armik.cli.helptext import add_command
from armik.errors import ArmikError, BusError, ConfigError, PortError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the hardware commands (ports, scan, setup-motors, calibrate, mirror, demo) to ``sub``."""
    p = add_command(
        sub, "ports", help="list serial ports, marking likely Dynamixel adapters",
        description="List the serial ports, marking those that look like a Dynamixel adapter "
        "(U2D2, OpenRB, ...). Not in the list? See firmware_notes/ (dialout group, cable).",
        example=["armik ports"])
    p.set_defaults(func=run_ports)

    p = add_command(
        sub, "scan", help="find servos: ID, model, firmware and baud of each",
        description="Ping every ID at each baud rate and print the servos that answer: ID, "
        "model, firmware and baud. Without --port the only Dynamixel adapter found is used.",
        example=["armik scan --port /dev/ttyUSB0", "armik scan --all-bauds --ids 1-20"])
    p.add_argument("--port", help="serial port (default: the only Dynamixel adapter found)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--baud", type=int, help="scan one baud rate (default 57600 and 1000000)")
    g.add_argument("--all-bauds", action="store_true", help="scan every Dynamixel baud rate")
    p.add_argument("--ids", default="0-252", help="ID range, e.g. 1-20 (default 0-252)")
    p.set_defaults(func=run_scan)

    p = add_command(
        sub, "setup-motors", help="give new servos (ID 1, 57600) their ID and baud",
        description="Give new servos the IDs and baud rate of a hardware file, one at a "
        "time: when asked, connect only that servo (a new one answers as ID 1 at 57600 baud) "
        "and press Enter.",
        example=["armik setup-motors --hardware desk_arm --port /dev/ttyUSB0"])
    add_hardware_args(p, port_required=True)
    add_retries_arg(p, stream=False)
    p.set_defaults(func=run_setup_motors)

    p = add_command(
        sub, "calibrate", help="record zero ticks (and ranges) into a calibration file",
        description="Record each servo's zero tick: torque goes off, you hold the arm in its "
        "zero pose (every joint at 0) and press Enter; with --sweep, also each joint's range "
        "as you move it by hand. mirror, replay and record then apply the calibration file "
        "(unless --no-calibration). Without --port the servos are simulated.",
        example=["armik calibrate --hardware desk_arm --port /dev/ttyUSB0 --sweep"])
    add_hardware_args(p)
    p.add_argument("--sweep", action="store_true", help="also record each joint's range")
    p.add_argument("--output", type=Path, help="calibration file (default: <name>.calibration.toml "
                   "beside the hardware file; for a shipped one, in "
                   + str(data.user_dir() / "hardware") + ")")
    add_retries_arg(p, stream=False)
    p.set_defaults(func=run_calibrate)

    p = add_command(
        sub, "mirror", help="the viewer, mirrored live to the servos (or a sim bus)",
        description="Open the viewer and mirror its pose to the servos at the stream rate; "
        "every goal is checked against the joint and velocity limits before it is sent. In "
        "the window: T torque, E emergency stop, G follow the arm moved by hand. Without "
        "--port, and with an empty port in the hardware file, the servos are simulated in a "
        "process of their own. Torque goes off on exit and Ctrl-C unless --hold.",
        example=["armik mirror --hardware desk_arm --port /dev/ttyUSB0",
                 "armik mirror --hardware planar3 --no-view --pose-deg 10,20,30 --seconds 5"])
    p.add_argument("model", nargs="?", help="model name or file (default: the file's bus.model)")
    add_hardware_args(p, hardware_required=False)
    _mirror_args(p)
    add_remote_args(p)
    p.set_defaults(func=run_mirror)

    p = add_command(
        sub, "demo", help="'armik mirror desk_arm' on a simulated bus",
        description="The desk arm (OpenManipulator-X) in the viewer, mirrored live to a "
        "simulated bus of five XM430-W350 servos started in its own process; their measured "
        "pose is drawn as a ghost. The same as 'armik mirror desk_arm --hardware desk_arm' "
        "without a port. --no-view streams the rest pose (or --pose-deg) without a window.",
        example=["armik demo", "armik demo --no-view --seconds 2"])
    _mirror_args(p)
    p.set_defaults(func=run_demo)


def add_hardware_args(p: argparse.ArgumentParser, *, port_required: bool = False,
                      hardware_required: bool = True) -> None:
    """``--hardware F`` and ``--port P`` for every command that drives servos."""
    p.add_argument("--hardware", required=hardware_required, metavar="F",
                   help="hardware file, or a name: " + ", ".join(data.names("hardware"))
                   + " (shipped) or a file in " + str(data.user_dir() / "hardware"))
    p.add_argument("--port", required=port_required,
                   help="serial port, e.g. /dev/ttyUSB0" + ("" if port_required else
                        " (default: the file's port, or a simulated bus if it has none)"))


def add_remote_args(p: argparse.ArgumentParser) -> None:
    """``--remote ENDPOINT`` (an arm served by ``armik serve``) and its companions."""
    p.add_argument("--remote", metavar="ENDPOINT",
                   help="use the arm served by 'armik serve' at ENDPOINT (e.g. "
                   "tcp/192.168.1.20:7447) instead of a local port")
    p.add_argument("--remote-name", metavar="NAME",
                   help="with --remote: the served arm's name (default: the only one)")
    p.add_argument("--remote-config", type=Path, metavar="FILE",
                   help="with --remote: a Zenoh JSON5 configuration (TLS, user/password)")


def add_calibration_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--no-calibration`` to a hardware command's parser ``p``."""
    p.add_argument("--no-calibration", action="store_true",
                   help="ignore the hardware file's calibration (<name>.calibration.toml)")


def _mirror_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hold", action="store_true",
                   help="keep torque on at exit (an unbraked arm falls when torque goes off)")
    p.add_argument("--no-view", action="store_true",
                   help="no window: stream a fixed pose (--pose-deg) and print the bus status")
    p.add_argument("--pose-deg", help="with --no-view: comma-separated joint angles [deg] in "
                   "file order (default: the model's rest pose)")
    p.add_argument("--seconds", type=float, help="with --no-view: stop after this long")
    add_calibration_arg(p)
    p.add_argument("--max-frames", type=int, default=None, help=argparse.SUPPRESS)  # tests
    add_retries_arg(p, stream=True)


MAX_RETRIES = 20


def _retries(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= MAX_RETRIES:
        raise argparse.ArgumentTypeError(f"must be a whole number within 0..{MAX_RETRIES}, "
                                         f"got {text!r}")
    return n


def add_retries_arg(p: argparse.ArgumentParser, *, stream: bool) -> None:
    """``--retries N`` (checked at parse time) for every command that talks to servos."""
    extra = ("; a servo is declared lost after max(3, N+1) failed cycles in a row"
             if stream else "")
    p.add_argument("--retries", type=_retries, default=2, metavar="N",
                   help=f"retries after a timeout or corrupt packet (default 2){extra}")


# --------------------------------------------------------------------------- shared helpers


def resolve_hardware(name: str) -> Path:
    """A hardware file path, or a name: the user folder's file, else a shipped one."""
    return data.resolve("hardware", name)


def load_config(name: str, *, calibration: bool = True):  # type: ignore[no-untyped-def]
    """The hardware file ``name`` (a path or a name) read and checked, with its calibration applied
    unless ``calibration`` is False; returns ``(config, catalog)``."""
    from armik.hardware.calibration import apply_calibration, load_calibration
    from armik.hardware.config import load_hardware
    from armik.hardware.registers import load_catalog

    catalog = load_catalog()
    path = resolve_hardware(name)
    cfg = load_hardware(path, catalog)
    cal = data.calibration_file(path)
    if calibration and cal.exists():
        cfg = apply_calibration(cfg, load_calibration(cal, cfg, catalog))
    return cfg, catalog


@contextlib.contextmanager
def bus_port(cfg, port: str | None) -> Iterator[str]:  # type: ignore[no-untyped-def]
    """The port to use: the given one, the file's, or a sim bus started in its own process."""
    chosen = port or cfg.bus.port
    if chosen:
        yield chosen
        return
    from armik.hardware.simproc import SimProcess

    if cfg.path is None:
        raise ConfigError("no port given and no hardware file to start a simulated bus from",
                          hint="pass --port")
    print(f"armik: no port given: starting a simulated bus for {cfg.path.name}", file=sys.stderr)
    with SimProcess(cfg.path) as sim_port:
        yield sim_port


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt too, so every context manager undoes its work."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


#: The mirror's frame rate cap [Hz]: an uncapped viewer (offscreen, or a driver without vsync)
#: takes a core and the GIL from the stream and the simulated bus on a 2-core machine.
MIRROR_MAX_FPS = 60.0
#: sys.setswitchinterval while a stream shares the process with a viewer [s] (Python's is 5 ms).
SWITCH_INTERVAL_S = 0.0005


@contextlib.contextmanager
def responsive_threads(interval_s: float = SWITCH_INTERVAL_S) -> Iterator[None]:
    """Let the stream thread have the GIL soon after it wakes. A thread that wakes (a reply
    arrived, its sleep ended) waits for the running thread to give up the GIL, which Python
    forces only every switch interval (5 ms); the viewer's main thread runs Python almost all
    the time, and the stream needs the GIL several times a cycle, so at 5 ms a 100 Hz stream
    ran at ~40 Hz next to the viewer and its gaps reached the Bus Watchdog's 300 ms on a
    loaded 2-core host (benchmarks/soak_demo.py). Restored on the way out."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(interval_s)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def _ask(prompt: str) -> str:
    print(prompt, end="", flush=True)
    line = sys.stdin.readline()
    if not line:
        raise ArmikError("stdin closed; nothing recorded")
    return line.strip()


# --------------------------------------------------------------------------- ports / scan


def run_ports(args: argparse.Namespace) -> int:
    """``armik ports``: list the serial ports, marking likely Dynamixel adapters; returns the exit
    status."""
    from armik.hardware.scan import list_serial_ports

    ports = list_serial_ports()
    if not ports:
        print("no serial ports found; plug in the U2D2 (or run 'armik demo' for a simulated bus)")
        return 0
    print(f"{'port':<20} {'description':<40} dynamixel adapter")
    for p in ports:
        print(f"{p.device:<20} {p.description[:40]:<40} {p.adapter or '-'}")
    return 0


def _parse_ids(text: str) -> range:
    try:
        lo, _, hi = text.partition("-")
        r = range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise ConfigError(f"bad ID range '{text}'", field="--ids", hint="write e.g. 1-20") from None
    if not r or r.start < 0 or r.stop > 253:
        raise ConfigError(f"ID range '{text}' must lie within 0-252", field="--ids")
    return r


def _default_port() -> str:
    from armik.hardware.scan import list_serial_ports

    ports = list_serial_ports()
    adapters = [p for p in ports if p.adapter]
    if len(adapters) == 1:
        return adapters[0].device
    found = ", ".join(p.device for p in ports) or "none"
    raise PortError(f"no --port given and {len(adapters)} Dynamixel adapters found (ports: "
                    f"{found}); pass --port")


def run_scan(args: argparse.Namespace) -> int:
    """``armik scan``: find the servos answering on a port; returns the exit status."""
    from armik.hardware.bus import Bus
    from armik.hardware.registers import load_catalog
    from armik.hardware.scan import ALL_BAUDS, scan

    catalog = load_catalog()
    port = args.port or _default_port()
    bauds = ALL_BAUDS if args.all_bauds else ((args.baud,) if args.baud else (57600, 1_000_000))
    ids = _parse_ids(args.ids)
    t0 = time.perf_counter()
    with Bus(port, bauds[0], catalog=catalog) as bus:
        found = scan(bus, catalog, bauds=bauds, ids=ids)
    dt = time.perf_counter() - t0
    if not found:
        tried = ", ".join(str(b) for b in bauds)
        hint = "" if args.all_bauds else "; 'armik scan --all-bauds' tries every baud rate"
        raise BusError(f"no servo answered on {port} at {tried} baud (IDs {ids.start}-"
                       f"{ids.stop - 1}){hint}")
    print(f"{'id':>4} {'model':<14} {'number':>6} {'firmware':>8} {'baud':>8}")
    for f in found:
        print(f"{f.id:>4} {f.model:<14} {f.model_number:>6} {f.firmware:>8} {f.baud:>8}")
    print(f"{len(found)} servo(s) in {dt:.1f} s")
    return 0


# --------------------------------------------------------------------------- setup-motors


def run_setup_motors(args: argparse.Namespace, ask: Callable[[str], str] = _ask) -> int:
    """``armik setup-motors``: give each servo of the hardware file its ID and baud rate, one at a
    time; returns the exit status."""
    from armik.hardware.setup import setup_one

    cfg, catalog = load_config(args.hardware, calibration=False)
    for s in cfg.servos:
        ask(f"connect ONLY the servo for '{s.joint}' (a new {s.model}), then press Enter ")
        msg = setup_one(args.port, cfg, s, catalog, retries=args.retries)
        print(msg)
    print("all servos set up; connect them together and run 'armik scan'")
    return 0


# --------------------------------------------------------------------------- calibrate


def run_calibrate(args: argparse.Namespace, ask: Callable[[str], str] = _ask) -> int:
    """``armik calibrate``: record each servo's zero and range, then save the calibration file;
    returns the exit status."""
    from armik.hardware.arm import Arm
    from armik.hardware.calibration import Calibration, ServoCalibration, save_calibration

    cfg, catalog = load_config(args.hardware, calibration=False)
    hw_path = resolve_hardware(args.hardware)
    out = args.output or data.calibration_file(hw_path)
    with sigterm_as_interrupt(), bus_port(cfg, args.port) as port:
        arm = Arm(cfg, catalog, port=port, check_limits=False,
                  retries=args.retries)
        with arm:
            arm.disable()
            ask("torque is off: hold the arm in its zero pose (every joint at 0), press Enter ")
            zero = arm.read_positions()
            lo = hi = None
            if args.sweep:
                lo, hi = _sweep(arm, ask)
    servos = tuple(
        ServoCalibration(
            id=s.id, joint=s.joint, zero_tick=int(zero[k]),
            min_tick=None if lo is None else int(lo[k]),
            max_tick=None if hi is None else int(hi[k]),
        )
        for k, s in enumerate(cfg.servos)
    )
    if args.output is None:  # a shipped hardware file's calibration goes to the user folder
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ConfigError(f"cannot create the folder: {err.strerror}", path=out.parent,
                              hint="set ARMIK_HOME to a writable folder, or pass --output"
                              ) from None
    save_calibration(out, Calibration(hardware=hw_path.name, servos=servos))
    for s in servos:
        extra = "" if s.min_tick is None else f"  range {s.min_tick}..{s.max_tick}"
        print(f"servo {s.id:>3} {s.joint:<12} zero_tick {s.zero_tick}{extra}")
    print(f"wrote {out}")
    return 0


def _sweep(arm, ask):  # type: ignore[no-untyped-def]
    stop = threading.Event()
    lo = hi = arm.read_positions()

    def sample() -> None:
        nonlocal lo, hi
        while not stop.is_set():
            try:
                p = arm.read_positions()
            except ArmikError:
                continue
            lo, hi = np.minimum(lo, p), np.maximum(hi, p)
            stop.wait(0.02)

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    try:
        ask("move every joint through its whole range by hand, then press Enter ")
    finally:
        stop.set()
        t.join()
    return lo, hi


# --------------------------------------------------------------------------- mirror / demo


def run_mirror(args: argparse.Namespace) -> int:
    """``armik mirror``: the viewer with the model mirrored to the servos (torque off on exit unless
    --hold); returns the exit status."""
    import armik
    from armik.hardware.arm import Arm
    from armik.hardware.config import check_against_model
    from armik.hardware.config import q_index as servo_q_index
    from armik.hardware.link import HardwareLink
    from armik.hardware.stream import Stream

    if getattr(args, "remote", None):  # demo has no --remote
        from armik.cli.remote import mirror_remote

        with sigterm_as_interrupt(), responsive_threads():
            return mirror_remote(args, headless=_headless, view=_view, preload=_preload_viewer)
    if not args.hardware:
        raise ConfigError("mirror needs --hardware F (a local bus) or --remote ENDPOINT (an "
                          "arm served by 'armik serve')", field="--hardware")
    cfg, catalog = load_config(args.hardware, calibration=not args.no_calibration)
    model = armik.load_model(args.model or cfg.bus.model)
    if not args.no_view:
        _preload_viewer()
    check_against_model(cfg, model.joints)
    q_index = servo_q_index(cfg, model)
    with sigterm_as_interrupt(), responsive_threads(), bus_port(cfg, args.port) as port:
        arm = Arm(cfg, catalog, port=port, hold=args.hold, retries=args.retries)
        # with the window open a lost servo is waited for (the HUD says "reconnecting");
        # headless, nobody watches: a lost servo ends the run with one line and exit 2
        stream = Stream(arm, lost_after=max(3, args.retries + 1), reconnect=not args.no_view)
        with arm, contextlib.ExitStack() as stack:
            stack.callback(stream.stop)
            link = HardwareLink(stream, q_index, model.dof)
            if args.no_view:
                stream.start()
                return _headless(args, model, cfg, link)
            # torque goes on once the window is up: opening it (GL context, shaders, fonts)
            # holds the GIL for long stretches, and a stream starved then while it arms the
            # servos' Bus Watchdog one by one let it fire on the first ones
            _view(model, link, args.max_frames, start=stream.start)
    return 0


def _headless(args, model, cfg, link) -> int:  # type: ignore[no-untyped-def]
    """Stream a fixed pose without a window; ``cfg`` is the hardware file, or None for a
    served arm (``link.failure()`` then says when it is down)."""
    q = np.asarray(model.rest_pose(), dtype=np.float64).copy()
    n_servos = len(link.q_index)
    if args.pose_deg:
        try:
            values = [float(v) for v in args.pose_deg.split(",")]
        except ValueError:
            raise ConfigError(f"bad --pose-deg '{args.pose_deg}'", field="--pose-deg") from None
        if len(values) != n_servos:
            raise ConfigError(f"--pose-deg needs {n_servos} values, got {len(values)}",
                              field="--pose-deg")
        q[link.q_index] = np.radians(values)
    t_end = None if args.seconds is None else time.monotonic() + args.seconds
    last_print = 0.0
    print("streaming; Ctrl-C stops (torque goes off)", flush=True)
    while t_end is None or time.monotonic() < t_end:
        link.send(q)
        now = time.monotonic()
        if now - last_print > 1.0:
            last_print = now
            _print_status(link.status())
        if cfg is None:
            if failure := link.failure():
                raise BusError(failure)
        elif link.stream.state.value == "stopped":
            raise BusError(link.stream.message)
        time.sleep(0.02)
    _print_status(link.status())
    return 0


def _print_status(st) -> None:  # type: ignore[no-untyped-def]
    lat = "--" if st.latency_ms != st.latency_ms else f"{st.latency_ms:.1f}"  # NaN: none yet
    print(f"rate {st.rate_hz:.0f} Hz  latency {lat} ms  torque {'on' if st.torque_on else 'off'}"
          f"  {st.message}", flush=True)


def _preload_viewer() -> None:
    """Import the viewer's heavy native modules before any torque goes on: a Ctrl-C while a
    native extension initialises aborts the process (nanobind) instead of raising
    KeyboardInterrupt, which would skip the torque-off on exit."""
    import importlib

    from armik.viewer.window import prepare_gl_platform, quiet_pygame_environment

    quiet_pygame_environment()
    prepare_gl_platform()  # PyOpenGL's platform must be chosen before OpenGL is imported
    for name in ("pygame", "imgui_bundle", "imgui_bundle.python_backends.pygame_backend",
                 "armik.viewer.app", "armik.cli.hardware_view"):
        try:
            importlib.import_module(name)
        except ImportError:  # the viewer reports what is missing when it opens
            pass


def _view(model, link, max_frames: int | None,  # type: ignore[no-untyped-def]
          start: Callable[[], object] | None = None) -> None:
    """Run the window. Ctrl-C / SIGTERM ask the loop to end at its next frame (a signal raised
    inside a GL or ctypes call would surface as some other exception); a second one raises at
    once. Either way the caller's context managers then switch torque off. ``start`` is
    called once the window is open and has drawn its first frames (the stream's start)."""
    from armik.cli.hardware_view import MirrorExtension
    from armik.cli.quit_signals import quit_on_signals
    from armik.viewer.app import run_viewer
    from armik.viewer.timeline import anim_extensions  # K captures the servos in follow mode

    ext = MirrorExtension(link, on_ready=start)
    with quit_on_signals() as stop:
        run_viewer([model], link=link, extensions=(stop, ext, *anim_extensions()),
                   max_frames=max_frames, max_fps=MIRROR_MAX_FPS)


def run_demo(args: argparse.Namespace) -> int:
    """``armik demo``: ``mirror`` of the desk arm on a simulated bus; returns the exit status."""
    args.model = "desk_arm"
    args.hardware = "desk_arm"
    args.port = None
    return run_mirror(args)

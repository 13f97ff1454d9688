"""Suite-wide setup: the suite behaves the same however it was started, and every test runs
with an empty user folder (``$ARMIK_HOME``), so files in the real ``~/.config/armik`` cannot
change which model, hardware file or clip a name means.

The suite runs on pytest-xdist workers (``-n auto`` in pyproject.toml, see
:func:`auto_workers`); nothing is shared between tests beyond their own ``tmp_path``, ptys and
private X servers. The slowest files are sent to the workers first, so that no worker is left
with one of them at the end while the other idles."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from typing import Any

import pytest

#: Workers for ``-n auto`` per core when the host has a core to spare, and in all. About half of
#: the suite's wall time is tests waiting (on a stream's cycles, a served arm over the loopback,
#: a child process, Xvfb): measured on the 2-core machine, 2 workers used ~1.1 cores over the
#: run. Two workers a core fill those waits.
WORKERS_PER_IDLE_CORE, MAX_WORKERS = 2, 4
#: On a host already busy (1-minute load average within half a core of the core count: another
#: suite, CPU hogs, a build), one worker a core, at most :data:`MAX_BUSY_WORKERS`: more would
#: only queue for the same cores, and the timing-sensitive tests would get less of a core each.
#: The same rule as the sim's spin (``sim/transport.py``).
MAX_BUSY_WORKERS = 2


def auto_workers(cores: int, load: float) -> int:
    """Workers for ``-n auto`` on ``cores`` cores at 1-minute load average ``load``."""
    if load < cores - 0.5:
        return max(1, min(MAX_WORKERS, WORKERS_PER_IDLE_CORE * cores))
    return max(1, min(MAX_BUSY_WORKERS, cores))

#: Test files that take the longest (measured, seconds of CPU on the 2-core machine), run
#: first; the rest keep their order.
SLOW_FIRST = (
    "tests/test_wheel.py",
    "tests/test_fuzz_inputs.py",
    "tests/hardware/test_cli_sim.py",
    "tests/anim/test_render.py",
    "tests/core/test_codegen.py",
    "tests/viewer/test_viewer_app.py",
    "tests/viewer/test_view_signals.py",
    "tests/core/test_step_reference.py",
    "tests/core/test_reference.py",
    "tests/hardware/test_stream_sim.py",
    "tests/sim/test_sim_cli.py",
)


#: Tests that measure against a real clock through a pty, a stream or an X server, which
#: failed on a loaded host (issue 11) or beside the other worker: each runs alone (marked
#: ``serial``; the other worker waits between its tests, see :func:`pytest_runtest_protocol`).
SERIAL = (
    "tests/hardware/test_bus_resync.py::",
    "tests/hardware/test_mirror_view.py::",
    "tests/hardware/test_stream_sim.py::test_every_goal_received_is_inside_limits_and_step_",
    "tests/hardware/test_stream_sim.py::test_present_velocity_in_joint_units",
    "tests/hardware/test_cli_sim.py::test_torque_off_after_a_signal_to_a_running_mirror",
    "tests/hardware/test_cli_sim.py::test_demo_runs_the_desk_arm_on_a_sim_bus_in_its_own_",
    "tests/hardware/test_reconnect_sim.py::",
    "tests/test_cli_output.py::test_a_servo_unplugged_mid_stream_is_one_line",
    "tests/viewer/test_viewer_xvfb.py::",
)

#: The environment variable naming this session's folder (made by the controller, inherited
#: by its workers; a second suite on the machine has its own).
_SESSION_DIR = "ARMIK_TEST_SESSION_DIR"


_AUTO = pytest.StashKey[str]()


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    cores, load = len(os.sched_getaffinity(0)), os.getloadavg()[0]
    n = auto_workers(cores, load)
    config.stash[_AUTO] = f"-n auto: {n} workers ({cores} cores, load average {load:.1f})"
    return n


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    if _AUTO in config.stash:
        terminalreporter.write_line(config.stash[_AUTO])


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {path: k for k, path in enumerate(SLOW_FIRST)}

    def key(item: pytest.Item) -> int:
        return rank.get(item.nodeid.split("::", 1)[0], len(rank))

    items.sort(key=key)  # stable: within a file, and among the rest, the order stays
    _scale_examples(items)
    for item in items:
        if item.nodeid.startswith(SERIAL):
            item.add_marker(pytest.mark.serial)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """On xdist workers: a ``serial`` test runs while no other test of this session does.
    Every test holds the lock ``run`` shared, a serial one exclusive; ``gate`` is held while a
    lock on ``run`` is taken, and by a serial test until it ends, so that a waiting serial test
    is not starved by the other worker's stream of short tests. Taken outside pytest-timeout's
    wrapper (tryfirst): the wait is not part of any test's timeout."""
    folder = os.environ.get(_SESSION_DIR)
    if folder is None or not hasattr(item.config, "workerinput"):
        yield
        return
    import fcntl

    serial = item.get_closest_marker("serial") is not None
    with open(os.path.join(folder, "gate"), "a") as gate, \
            open(os.path.join(folder, "run"), "a") as run:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(run, fcntl.LOCK_EX if serial else fcntl.LOCK_SH)
        finally:
            if not serial:
                fcntl.flock(gate, fcntl.LOCK_UN)
        yield  # closing the files releases both locks


def _compile_once(config: pytest.Config) -> None:
    """With PYTHONDONTWRITEBYTECODE set, every process this suite starts (the workers and the
    ~170 ``python -m armik`` / ``-m sim`` children) compiles armik and sim from source again.
    Instead they share one bytecode cache in a temporary folder (PYTHONPYCACHEPREFIX), removed
    at the end: still nothing is written beside the sources."""
    if not os.environ.get("PYTHONDONTWRITEBYTECODE") or hasattr(config, "workerinput"):
        return
    import tempfile

    config.stash[_PYCACHE] = folder = tempfile.mkdtemp(prefix="armik-tests-pycache-")
    os.environ.pop("PYTHONDONTWRITEBYTECODE")
    os.environ["PYTHONPYCACHEPREFIX"] = folder
    _warm(config)


#: Set in the one process that fills the new bytecode cache (:func:`_warm`).
_WARMING = "ARMIK_TESTS_WARMING"


def _warm(config: pytest.Config) -> None:
    """Fill the new cache once before the workers start. A cache under a prefix holds no
    bytecode at first, not even numpy's or hypothesis' (their own ``__pycache__`` is not read
    under a prefix), so every worker compiled all it imports, and pytest rewrote every test
    module, at the same time: 12.9 s of CPU to collect the suite with a cold cache, 4.0 s with
    a warm one (measured on the 2-core machine). One collection in a child process compiles
    each module once; the workers then read it. Only for a run with workers; a failure here is
    not reported (the workers' collection reports it)."""
    if os.environ.get(_WARMING) or hasattr(config, "workerinput"):
        return
    workers = config.getoption("numprocesses", None)
    if not workers or config.getoption("collectonly", False):
        return
    import subprocess
    import sys

    command = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0",
               "-p", "no:cacheprovider", "--rootdir", str(config.rootpath), *config.args]
    try:
        subprocess.run(command, env={**os.environ, _WARMING: "1"}, cwd=config.rootpath,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, timeout=300, check=False)
    except subprocess.TimeoutExpired:
        pass


_PYCACHE = pytest.StashKey[str]()
_FOLDER = pytest.StashKey[str]()


def pytest_unconfigure(config: pytest.Config) -> None:
    session = config.stash.get(_FOLDER, None)
    if session is not None:
        import shutil

        shutil.rmtree(session, ignore_errors=True)
        os.environ.pop(_SESSION_DIR, None)
    folder = config.stash.get(_PYCACHE, None)
    if folder is not None:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop("PYTHONPYCACHEPREFIX", None)
        os.environ["PYTHONDONTWRITEBYTECODE"] = "1"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "serial: runs while no other test of the session does")
    if not hasattr(config, "workerinput"):  # the controller (or a run without workers)
        import tempfile

        config.stash[_FOLDER] = folder = tempfile.mkdtemp(prefix="armik-tests-")
        os.environ[_SESSION_DIR] = folder
    _compile_once(config)
    # Every test and the armik processes it starts solve IK on the float path unless the run
    # asks otherwise (ARMIK_JIT=1 or auto): with the default "auto" a process turns to the
    # compiled kernels after a second of IK if numba's cache holds them, so which path a test
    # took would depend on what ran before it on this machine. tests/core/test_jit.py holds
    # the compiled path equal to the reference and to the float path, explicitly.
    os.environ.setdefault("ARMIK_JIT", "0")
    # A command started with `&` from a non-interactive shell (a script running two suites side
    # by side, CI steps in the background) starts with SIGINT ignored, and every process it
    # spawns inherits that: an `armik mirror` under test then ignored the test's Ctrl-C and
    # never exited. Ctrl-C is what these tests deliver, so it gets its default meaning back
    # (KeyboardInterrupt here; children exec'ed from here start with the default action).
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    _timeouts_in_bus_time()
    _hypothesis_without_clocks()


#: The share of each property test's ``max_examples`` the suite runs (environment variable
#: ``ARMIK_EXAMPLES``, a factor in (0, 1]; 1 runs every example a test asks for). The suite's
#: default keeps a third: the properties run on every test run and on every CI run, at about a
#: third of the CPU the full counts took (they were a quarter of the suite's time); run with
#: ``ARMIK_EXAMPLES=1`` after a change to armik/core or sim's codecs, or before a release.
EXAMPLES_ENV = "ARMIK_EXAMPLES"
DEFAULT_EXAMPLES = 1 / 3
MIN_EXAMPLES = 10


def examples_factor() -> float:
    raw = os.environ.get(EXAMPLES_ENV, "")
    try:
        factor = float(raw) if raw else DEFAULT_EXAMPLES
    except ValueError:
        raise pytest.UsageError(f"{EXAMPLES_ENV}={raw!r}: give a factor in (0, 1]") from None
    if not 0 < factor <= 1:
        raise pytest.UsageError(f"{EXAMPLES_ENV}={raw!r}: give a factor in (0, 1]")
    return factor


def _scale_examples(items: list[pytest.Item]) -> None:
    """Each hypothesis test runs ``examples_factor()`` of its ``max_examples`` (at least
    :data:`MIN_EXAMPLES`, never more than it asked for)."""
    factor = examples_factor()
    if factor == 1:
        return
    from hypothesis import settings

    seen: set[int] = set()
    for item in items:
        fn = getattr(item, "obj", None)
        inner = getattr(fn, "_hypothesis_internal_use_settings", None)
        if inner is None or id(fn) in seen:
            continue
        seen.add(id(fn))
        n = inner.max_examples
        fn._hypothesis_internal_use_settings = settings(
            inner, max_examples=min(n, max(MIN_EXAMPLES, round(n * factor))))


def _hypothesis_without_clocks() -> None:
    """Hypothesis times every example (a 200 ms deadline, and a health check on slow data
    generation): on a loaded host a first example that imports a library, or any example
    while the test was not scheduled, failed the test as "flaky" though nothing in it was
    wrong (test_ros_format under two CPU hogs: 308 ms). What these tests check is values;
    speed lives in benchmarks/. So no deadline and no too-slow check, for every test (an
    explicit ``@settings`` still sets its own example count)."""
    from hypothesis import HealthCheck, settings

    settings.register_profile("armik", deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile("armik")


#: How much longer than its own timeout the SDK waits for a reply the in-process sim owes [ms].
PATIENCE_MS = 3_000.0


def _timeouts_in_bus_time() -> None:
    """The SDK's per-packet timeout (a few ms of wall time from the moment it sent) counts only
    time the simulated bus had to answer, when the sim serves the pty from a thread of this
    process (``SimBus.serve_pty()``).

    On a loaded host that thread can go unscheduled for longer than the whole timeout, and a
    reply the servo would have sent in time was then reported as a silent servo (issue 11's
    loaded runs: servo 15 "did not answer" during connect, a stream stopping before its port
    went away). Now, when the SDK's timeout has passed while the server still owes a reply
    (:meth:`sim.transport.PtyServer.owes_reply`: the instruction is unread, or its reply due
    and unwritten), it waits on, up to :data:`PATIENCE_MS` more (bytes that have arrived are
    the port's own rule, ExclusivePort.isPacketTimeout). A servo the sim keeps silent,
    or a reply it dates after the timeout (late-reply faults), still times out exactly as the
    SDK's would: the sim owes nothing then. Sims in a process of their own and real ports are
    untouched (no server of this process serves them)."""
    from dynamixel_sdk import PortHandler

    from armik.hardware.port import ExclusivePort
    from sim.transport import serving

    def isPacketTimeout(self: PortHandler) -> bool:  # noqa: N802 - the SDK's name
        waited = self.getTimeSinceStart()
        if waited <= self.packet_timeout:
            return False
        server = serving(self.port_name)
        if server is not None and waited < self.packet_timeout + PATIENCE_MS \
                and server.owes_reply():
            return False
        self.packet_timeout = 0
        return True

    # The ports report their bytes to the server of this process that serves them, so that it
    # can tell bytes still in the kernel's pty queue (see PtyServer.owes_reply).
    for cls in (PortHandler, ExclusivePort):
        _count_bytes(cls, serving)

    # A pty gets armik's longer reply timeout (is_pty), for a sim whose process may not be
    # scheduled; a pty served by this process keeps the SDK's own, exact, timeout: the wait
    # above covers it, and the fault tests' silent servos time out as fast as on a wire.
    sdk_set = ExclusivePort.setPacketTimeout

    def setPacketTimeout(self: ExclusivePort, packet_length: int) -> None:  # noqa: N802
        sdk_set(self, packet_length)
        if self.timeout_override_ms is None and serving(self.port_name) is not None:
            PortHandler.setPacketTimeout(self, packet_length)

    ExclusivePort.setPacketTimeout = setPacketTimeout  # type: ignore[method-assign]
    PortHandler.isPacketTimeout = isPacketTimeout


def _count_bytes(cls: type, serving: Any) -> None:
    """Wrap ``cls``'s own readPort, writePort and clearPort to report to ``serving(port)``."""
    read, write, clear = (cls.__dict__.get(n) for n in ("readPort", "writePort", "clearPort"))

    def readPort(self: Any, length: int) -> Any:  # noqa: N802 - the SDK's name
        data = read(self, length)
        server = serving(self.port_name)
        if server is not None and data:
            server.client_took(len(data))
        return data

    def writePort(self: Any, packet: Any) -> int:  # noqa: N802 - the SDK's name
        n: int = write(self, packet)
        server = serving(self.port_name)
        if server is not None and n > 0:
            server.client_wrote(n)
        return n

    def clearPort(self: Any) -> None:  # noqa: N802 - the SDK's name
        clear(self)
        server = serving(self.port_name)
        if server is not None:
            server.client_flushed()

    for name, fn, wrapper in (("readPort", read, readPort), ("writePort", write, writePort),
                              ("clearPort", clear, clearPort)):
        if fn is not None:
            setattr(cls, name, wrapper)


@pytest.fixture(scope="session", autouse=True)
def _empty_armik_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    old = os.environ.get("ARMIK_HOME")
    os.environ["ARMIK_HOME"] = str(tmp_path_factory.mktemp("armik_home"))
    yield
    if old is None:
        os.environ.pop("ARMIK_HOME", None)
    else:
        os.environ["ARMIK_HOME"] = old

"""The sim child that demo / mirror / calibrate / record start: stdin closed (it never takes the
user's keystrokes), the hardware file the user named (a relative path means the user's cwd),
and the checkout's sim package whatever the cwd holds."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from armik.cli.hardware import resolve_hardware
from armik.errors import BusError
from armik.hardware.simproc import SimProcess

pytestmark = [
    pytest.mark.timeout(90),
    # a pipe or temporary file left open is a ResourceWarning when it is collected: an error
    pytest.mark.filterwarnings("error::ResourceWarning"),
    pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning"),
]

ROOT = Path(__file__).resolve().parents[2]


def test_the_child_has_no_stdin_runs_in_the_users_cwd_and_reads_the_named_file(
        tmp_path, monkeypatch):
    (tmp_path / "arm.toml").write_text(resolve_hardware("planar3").read_text())
    decoy = tmp_path / "sim"  # a folder called sim in the user's cwd is not the simulator
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise SystemExit('the decoy sim was imported')\n")
    (decoy / "__main__.py").write_text("raise SystemExit('the decoy sim was run')\n")
    monkeypatch.chdir(tmp_path)
    sim = SimProcess(Path("arm.toml"))  # relative, as typed
    monkeypatch.chdir(ROOT)  # the cwd moving later does not change which file is meant
    assert sim.hardware == tmp_path / "arm.toml"
    monkeypatch.chdir(tmp_path)
    with sim as port:
        assert port.startswith("/dev/pts/")
        pid = sim.proc.pid
        assert os.readlink(f"/proc/{pid}/fd/0") == "/dev/null"
        assert Path(os.readlink(f"/proc/{pid}/cwd")) == tmp_path
        assert os.getpgid(pid) != os.getpgid(0)  # a Ctrl-C goes to armik, which stops it
    assert sim.proc is None


def _open_fds() -> dict[int, str]:
    fds = {}
    for fd in os.listdir("/proc/self/fd"):
        try:
            fds[int(fd)] = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:  # the listing's own fd, already closed
            pass
    return fds


def test_stop_closes_the_sims_pipe_and_stderr_file(tmp_path):
    import gc

    hw = tmp_path / "arm.toml"
    hw.write_text(resolve_hardware("planar3").read_text())
    before = _open_fds()
    for _ in range(2):  # a second start after a stop gets new files and closes them too
        sim = SimProcess(hw)
        with sim as port:
            assert port.startswith("/dev/pts/")
            opened = set(_open_fds()) - set(before)
            assert len(opened) >= 2, opened  # the stdout pipe and the stderr file at least
        assert sim.proc is None
        assert sim.stop() == ""  # stopping twice is harmless; the sim wrote no error line
        gc.collect()  # an unclosed file would warn here (an error in this module)
        assert _open_fds() == before


def test_a_sim_that_does_not_start_is_its_last_stderr_line_and_leaves_nothing_open(tmp_path):
    import gc

    hw = tmp_path / "arm.toml"
    hw.write_text("[bus]\nbaud = 1000000\nservo = 7\n")
    before = _open_fds()
    sim = SimProcess(hw)
    with pytest.raises(BusError, match=r"the simulated bus did not start \(python3 -m sim "
                                       r"--hardware .*arm\.toml\): sim: error: .*arm\.toml"):
        sim.start()
    assert sim.proc is None
    gc.collect()
    assert _open_fds() == before


def test_calibrate_gets_the_enter_and_a_relative_hardware_path_works_elsewhere(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    (work / "arm.toml").write_text(resolve_hardware("planar3").read_text())
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "armik", "calibrate", "--hardware", "arm.toml"],
                       cwd=work, env=env, input="\n", text=True, capture_output=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert "press Enter" in r.stdout and "wrote arm.calibration.toml" in r.stdout
    cal = (work / "arm.calibration.toml").read_text()
    assert cal.count("zero_tick") == 3 and 'hardware = "arm.toml"' in cal
    assert sorted(p.name for p in work.iterdir()) == ["arm.calibration.toml", "arm.toml"]


def test_a_ctrl_c_at_the_terminal_leaves_the_sim_up_until_the_arm_is_safe(tmp_path):
    """A terminal's Ctrl-C goes to the whole foreground process group. The sim child used to
    get it too and die at once, so making the arm safe failed: an ERROR, a WARNING and an
    error line, exit 2. In its own group it is stopped by armik after torque is off."""
    import select
    import signal
    import time

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "armik", "demo", "--no-view", "--seconds", "60"],
                         cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline, seen = time.monotonic() + 40, ""
        while "torque on" not in seen and time.monotonic() < deadline and p.poll() is None:
            if select.select([p.stdout], [], [], 0.5)[0]:
                seen += os.read(p.stdout.fileno(), 4096).decode("utf-8", "replace")
        assert "torque on" in seen, (seen, p.poll())
        os.killpg(p.pid, signal.SIGINT)  # as the terminal does: armik and all it started
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    faults = [ln for ln in err.splitlines()
              if ln.startswith(("armik: ERROR", "armik: WARNING", "armik: error"))]
    assert faults == [] and p.returncode in (0, 130), (p.returncode, err)

"""``armik view`` on SIGTERM or Ctrl-C: the window closes at its next frame, then armik says
``armik: interrupted`` and exits 130 (as ``render`` does), never a quiet exit 0 (SDL's own
handler used to turn SIGTERM into a window close) and never a traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.timeout(180)


def _window_is_up(pid: int) -> bool:
    """True once the process has a GL context: glvnd loads the vendor's EGL or GLX library
    (``libEGL_mesa``, ``libGLX_nvidia``...) only when a display and context are created."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
    return "libEGL_" in maps or "libGLX_" in maps


def _view_until_its_window_is_up(tmp_path: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, SDL_VIDEODRIVER="offscreen", PYOPENGL_PLATFORM="egl",
               SDL_AUDIODRIVER="dummy", PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "armik", "view", "planar3", "--report",
         str(tmp_path / "state.json")],
        cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not _window_is_up(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None and _window_is_up(proc.pid), proc.poll()
    return proc


@pytest.mark.parametrize(("signame", "after_s"),
                         [("SIGTERM", 0.0), ("SIGTERM", 1.5), ("SIGINT", 1.5)])
def test_a_signal_closes_the_window_and_exits_130_with_one_line(tmp_path, signame, after_s):
    proc = _view_until_its_window_is_up(tmp_path)
    try:
        time.sleep(after_s)  # as the context is made, and once frames are being drawn
        proc.send_signal(getattr(signal, signame))
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (proc.returncode, err)
    assert err.splitlines() == ["armik: interrupted"] and out == ""
    # the loop ended through its own exit (the report is written as the window closes)
    state = json.loads((tmp_path / "state.json").read_text())
    assert state["model"] == "planar3" and state["frames"] >= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]


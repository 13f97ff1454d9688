"""The viewer's GL context rasterises on its own thread under llvmpipe (no ``llvmpipe-N``
threads) unless the user sets ``LP_NUM_THREADS``: Mesa 22.3's rasteriser threads can unlock a
fence's mutex after the viewer freed the fence, corrupting the heap (the ``mirror --remote``
SIGSEGV of issue 16; see :data:`armik.viewer.window.LLVMPIPE_THREADS`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# A fresh process (the driver reads LP_NUM_THREADS once, when its first context is made): open
# the window the viewer opens, draw and finish a frame, list the process's threads by name.
CHILD = """
import glob, json
from armik.viewer.window import open_window
open_window((160, 120), "threads")
from OpenGL import GL
GL.glClearColor(0.2, 0.3, 0.4, 1.0)
GL.glClear(GL.GL_COLOR_BUFFER_BIT)
GL.glFinish()
names = []
for comm in glob.glob("/proc/self/task/*/comm"):
    with open(comm) as f:
        names.append(f.read().strip())
print(json.dumps({"renderer": GL.glGetString(GL.GL_RENDERER).decode(), "threads": names}))
"""


def _threads(**env: str) -> tuple[str, list[str]]:
    base = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    base.update(PYTHONPATH=str(ROOT), SDL_VIDEODRIVER="offscreen", **env)
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, env=base, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    return got["renderer"], got["threads"]


def test_the_viewer_window_has_no_llvmpipe_rasteriser_threads():
    renderer, names = _threads()
    assert not [n for n in names if n.startswith("llvmpipe-")], (renderer, names)
    assert any(n.startswith("python") for n in names)  # the listing does see threads


def test_a_users_lp_num_threads_is_kept():
    renderer, names = _threads(LP_NUM_THREADS="2")
    raster = sorted(n for n in names if n.startswith("llvmpipe-"))
    if "llvmpipe" in renderer:  # the driver the setting is for: its two threads run
        assert raster == ["llvmpipe-0", "llvmpipe-1"], names
    else:
        assert raster == [], (renderer, names)

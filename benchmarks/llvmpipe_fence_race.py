"""Reproduce the llvmpipe fence race behind issue 16's ``mirror --remote`` SIGSEGV, and show the
viewer's setting (:data:`armik.viewer.window.LLVMPIPE_THREADS`) avoids it.

Run by hand: ``python3 benchmarks/llvmpipe_fence_race.py [--runs N] [--seconds S]`` (needs a C
compiler, ``cc``, and Mesa's llvmpipe). Prints, per setting, how many runs crashed.

Mesa 22.3's rasteriser thread signals a scene's fence under the fence's mutex: count++,
broadcast, unlock. The GL thread, looking for a free scene, reads the count without the lock
and, once it equals the rank, recycles the scene and drops the fence, which frees it when no
newer flush holds it. If the rasteriser thread has not unlocked yet, its unlock writes into
the freed block (the lock word and owner zeroed: what the crashed mirror's core showed). The
window is a few instructions wide; a loaded host widens it by preempting the rasteriser thread
there, which is why the crash needed load. Here a preloaded shim widens it on purpose: on
``llvmpipe-N`` threads every 8th ``pthread_cond_broadcast`` is followed by a 20 ms sleep, and
glibc's tcache and fastbins are off (``GLIBC_TUNABLES``), so a freed fence goes straight to the
unsorted bin, where the stray write breaks a list pointer that the next malloc or free checks.

Each run opens the viewer's window (:func:`armik.viewer.window.open_window`, offscreen) in a
child process and flushes small frames for ``--seconds``. Measured at load ~15 on 2 cores:
two rasteriser threads (``LP_NUM_THREADS=2``, what Mesa picks on 2 cores) crashed 2 of 2 runs
of 30 s (SIGSEGV, ``free(): corrupted unsorted chunks``) and 1 of 2 of 20 s; the viewer's
setting (none) 0 of 4, drawing 2-5 times the frames of a surviving threaded run. The same shim
on ``armik mirror --remote`` (200 frames each, served sim arm): 3 of 36 runs crashed with two
threads, 0 of 36 with the viewer's setting.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SHIM = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <string.h>
#include <time.h>
static int (*real_bc)(pthread_cond_t *);
static __thread unsigned n;
int pthread_cond_broadcast(pthread_cond_t *c) {
    if (!real_bc) real_bc = dlsym(RTLD_NEXT, "pthread_cond_broadcast");
    int r = real_bc(c);
    char name[32] = {0};
    pthread_getname_np(pthread_self(), name, sizeof name);
    if (strncmp(name, "llvmpipe-", 9) == 0 && ++n % 8 == 0) {
        struct timespec ts = {0, 20000000};
        nanosleep(&ts, 0);
    }
    return r;
}
"""

CHILD = """
import sys, threading, time
from armik.viewer.window import open_window
open_window((320, 240), "fence race")
from OpenGL import GL
stop = False
def churn():  # small allocations and frees beside the GL thread, as a state callback makes
    while not stop:
        junk = [bytearray(100) for _ in range(50)]
        del junk
threading.Thread(target=churn, daemon=True).start()
t0, n = time.monotonic(), 0
while time.monotonic() - t0 < float(sys.argv[1]):
    GL.glClearColor(n % 7 / 7, 0.2, 0.3, 1.0)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT)
    GL.glBegin(GL.GL_TRIANGLES)
    GL.glVertex2f(-1, -1); GL.glVertex2f(1, -1); GL.glVertex2f(0, 1)
    GL.glEnd()
    GL.glFlush()
    n += 1
stop = True
print(n)
"""


def run(threads: str | None, seconds: float, shim: Path) -> tuple[int, str]:
    """(return code, last output line) of one child; ``threads`` None: the viewer's default."""
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    env.update(PYTHONPATH=str(ROOT), SDL_VIDEODRIVER="offscreen", LD_PRELOAD=str(shim),
               GLIBC_TUNABLES="glibc.malloc.tcache_count=0:glibc.malloc.mxfast=0")
    if threads is not None:
        env["LP_NUM_THREADS"] = threads
    p = subprocess.run([sys.executable, "-c", CHILD, str(seconds)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=seconds + 120)
    lines = (p.stdout + p.stderr).strip().splitlines()
    return p.returncode, lines[-1] if lines else ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        print("llvmpipe_fence_race: no C compiler (cc) to build the shim; install gcc",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        src, shim = Path(tmp) / "widen.c", Path(tmp) / "widen.so"
        src.write_text(SHIM)
        subprocess.run([cc, "-O1", "-shared", "-fPIC", "-o", str(shim), str(src), "-ldl"],
                       check=True)
        print(f"{args.runs} runs of {args.seconds:g} s each, race window widened; load average "
              f"{os.getloadavg()[0]:.1f}")
        for label, threads in (("LP_NUM_THREADS=2", "2"), ("viewer default", None)):
            crashed, frames = 0, []
            for _ in range(args.runs):
                rc, last = run(threads, args.seconds, shim)
                if rc != 0:
                    crashed += 1
                elif last.isdigit():
                    frames.append(int(last))
            shown = "/".join(str(f) for f in frames) or "-"
            print(f"{label:18s} crashed {crashed} of {args.runs}; frames of the others {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

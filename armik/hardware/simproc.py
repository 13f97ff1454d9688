"""Start ``python3 -m sim --hardware F`` in its own process and hand back its pty path.

``armik mirror`` without ``--port`` (and ``armik demo``) use this, so the simulated servos live
in a separate process exactly like real ones: killing armik leaves them running with their Bus
Watchdog, and a crash in one side cannot corrupt the other. armik imports nothing from sim/.
"""

from __future__ import annotations

import importlib.util
import select
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import IO

from armik.errors import BusError


def sim_root() -> Path:
    """The folder holding the ``sim`` package (the checkout, or site-packages of a wheel).

    Only located, never imported: armik uses sim/ as a separate program."""
    spec = importlib.util.find_spec("sim")
    if spec is None or spec.origin is None:
        raise BusError("the simulator (package 'sim') is not installed; reinstall armik, or "
                       "pass --port for a real bus")
    return Path(spec.origin).resolve().parents[1]


#: ``python -c`` program: the checkout's sim/ first on sys.path (not a ``sim`` that happens to
#: be in the user's cwd), then ``python3 -m sim`` with the remaining arguments.
_LAUNCH = ("import runpy, sys; sys.path.insert(0, sys.argv.pop(1)); "
           "sys.argv[0] = 'python3 -m sim'; runpy.run_module('sim', run_name='__main__')")


class SimProcess:
    """``with SimProcess(hardware_file) as port: ...``; extra ``args`` go to ``python3 -m sim``."""

    def __init__(self, hardware: Path, *, args: tuple[str, ...] = (), timeout_s: float = 10.0):
        # absolute now, against the user's cwd: the child must read the file the user named
        self.hardware = Path(hardware).absolute()
        self.args = args
        self.timeout_s = timeout_s
        self.proc: subprocess.Popen[str] | None = None
        self.port = ""
        self._stderr: IO[bytes] | None = None
        self._drainer: threading.Thread | None = None

    def start(self) -> str:
        """Launch ``python3 -m sim`` for the hardware file (stdin closed, own process group)
        and return the pty path it prints, waiting at most ``timeout_s`` [s]. BusError with
        the sim's last stderr line if it does not start; the child is stopped then."""
        root = sim_root()  # _LAUNCH puts it first on the child's sys.path
        cmd = [sys.executable, "-c", _LAUNCH, str(root), "--hardware",
               str(self.hardware.resolve()), *self.args]
        self._stderr = tempfile.TemporaryFile()
        # stdin closed: the sim reads fault commands from its stdin, and would otherwise take
        # the user's keystrokes (the Enter `armik calibrate` waits for). It runs in the user's
        # cwd (any relative path it is given means what the user meant), in its own process
        # group (a Ctrl-C reaches armik, which makes the arm safe and then stops the sim).
        try:
            self.proc = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._stderr,
                text=True, start_new_session=True,
            )
        except OSError as exc:
            self._close_stderr()
            raise BusError(f"cannot start the simulated bus ({sys.executable}): "
                           f"{exc.strerror}") from None
        if self.proc.stdout is None:  # pragma: no cover - PIPE always gives one
            raise BusError("the simulated bus gave no stdout")
        deadline = time.monotonic() + self.timeout_s
        line = ""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.1)
            if ready:
                line = self.proc.stdout.readline().strip()
                break
            if self.proc.poll() is not None:
                break
        if not line.startswith("/dev/"):
            said = self.stop()
            raise BusError(
                f"the simulated bus did not start (python3 -m sim {' '.join(cmd[4:])}): "
                f"{said or line or 'no output'}"
            )
        self.port = line
        # keep reading stdout so a chatty sim never blocks on a full pipe
        self._drainer = threading.Thread(target=self._drain, daemon=True)
        self._drainer.start()
        return line

    def _drain(self) -> None:
        proc = self.proc
        if proc is not None and proc.stdout is not None:
            try:
                for _ in proc.stdout:
                    pass
            except (OSError, ValueError):
                pass

    def stop(self) -> str:
        """End the sim: SIGTERM, then SIGKILL if it has not exited within 5 s; its pipe and
        stderr file are closed. Returns the last line the sim wrote on stderr (empty if none).
        Safe to call twice or before start."""
        proc = self.proc
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            # the child has exited, so its stdout is at EOF: the drain thread ends, and only
            # then is the pipe closed (never under a thread still reading it)
            drainer, self._drainer = self._drainer, None
            if drainer is not None:
                drainer.join(timeout=5.0)
            if proc.stdout is not None and not (drainer is not None and drainer.is_alive()):
                proc.stdout.close()
            self.proc = None
        return self._close_stderr()

    def _close_stderr(self) -> str:
        """Close the sim's stderr file; its last non-empty line (read from the last 4 KiB)."""
        log, self._stderr = self._stderr, None
        if log is None:
            return ""
        try:
            end = log.seek(0, 2)
            log.seek(max(0, end - 4096))
            tail = log.read().decode("utf-8", "replace").strip().splitlines()
        except OSError:
            tail = []
        finally:
            log.close()
        return tail[-1].strip() if tail else ""

    def __enter__(self) -> str:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

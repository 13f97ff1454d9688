"""Fixtures for the network tests: loopback only (explicit tcp/127.0.0.1 endpoints on a port the
kernel picks at run time, scouting off), separate processes (``armik serve`` and its clients),
a sim/ bus served over a pty in the test process so the servos' registers can be read."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from tests.hardware.conftest import HW, ROOT, catalog, planar_cfg, serve, sim_for, wait_for

__all__ = ["HW", "ROOT", "catalog", "planar_cfg", "serve", "sim_for", "wait_for"]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the kernel's choice; never a fixed number)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def env() -> dict[str, str]:
    # faulthandler: a crash in native code (Zenoh's threads, GL at exit: one windowed
    # `mirror --remote` exited on SIGSEGV once under load, unexplained) prints every
    # thread's Python stack to the stderr the test shows
    return {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONFAULTHANDLER": "1"}


class Proc:
    """A background ``python -m armik`` whose stdout/stderr lines are collected by threads (so
    a full pipe never blocks it)."""

    def __init__(self, *args: str, extra_env: dict[str, str] | None = None) -> None:
        self.args = args
        self.p = subprocess.Popen([sys.executable, "-m", "armik", *args], cwd=ROOT,
                                  env={**env(), **(extra_env or {})},
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [threading.Thread(target=self._read, args=(f, dst), daemon=True)
                         for f, dst in ((self.p.stdout, self.out), (self.p.stderr, self.err))]
        for t in self._readers:
            t.start()

    @staticmethod
    def _read(f, dst: list[str]) -> None:
        for line in f:
            dst.append(line.rstrip("\n"))

    def text(self) -> str:
        return "\n".join(self.out) + "\n--- stderr\n" + "\n".join(self.err)

    def wait_line(self, pred: Callable[[str], bool], timeout: float, what: str) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.out) + list(self.err):
                if pred(line):
                    return line
            if self.p.poll() is not None and not any(t.is_alive() for t in self._readers):
                break
            time.sleep(0.01)
        raise AssertionError(f"no line with {what} within {timeout} s:\n{self.text()}")

    def wait(self, timeout: float) -> int:
        try:
            rc = self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait(timeout=10)
            raise AssertionError(f"armik {' '.join(self.args)} did not end within {timeout} s:\n"
                                 f"{self.text()}") from None
        for t in self._readers:
            t.join(timeout=10)
        return rc

    def stop(self) -> None:
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=10)
        for t in self._readers:
            t.join(timeout=10)


@contextmanager
def running(*args: str) -> Iterator[Proc]:
    p = Proc(*args)
    try:
        yield p
    finally:
        p.stop()


@contextmanager
def served(port: str, *extra: str, hardware: str = "planar3") -> Iterator[tuple[Proc, str]]:
    """``armik serve`` of ``hardware`` on the sim ``port``, listening on a fresh loopback
    endpoint; yields (process, endpoint) once it says it is serving. ``--retries 20``: the
    loss detection of the in-process sim's pty under load is not under test here."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with running("serve", "--hardware", hardware, "--port", port, "--listen", endpoint,
                 "--retries", "20", *extra) as p:
        p.wait_line(lambda s: s.startswith("serving "), 60, "'serving'")
        yield p, endpoint


def zenoh_session(endpoint: str):
    """A Zenoh peer in the test process connected to ``endpoint`` only (no scouting, no
    listening)."""
    import json

    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(c)


@pytest.fixture
def clip_file(tmp_path: Path) -> Path:
    """A 3 s planar3 clip: rest -> (20, -30, 40) deg -> (10, -10, 20) deg (slow enough that a
    starved stream's gate, trimming each cycle's step to the velocity cap, still follows)."""
    import math

    p = tmp_path / "wave.toml"
    keys = [(0.0, (0, 0, 0)), (1.6, (20, -30, 40)), (3.0, (10, -10, 20))]
    body = "\n".join(f"[[keys]]\nt = {t}\nq = [{', '.join(str(math.radians(v)) for v in q)}]\n"
                     for t, q in keys)
    p.write_text('format = "armik-clip"\nversion = 1\nmodel = "planar3"\nname = "wave"\n'
                 'interpolation = "monotone"\njoints = ["j1", "j2", "j3"]\n\n' + body)
    return p

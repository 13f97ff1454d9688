"""Fixtures: sim/ buses served over a pty to the real dynamixel-sdk, and hardware configs."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from armik import data
from armik.hardware.config import HardwareConfig, load_hardware
from armik.hardware.registers import Catalog, load_catalog
from sim import SimBus, SimServo

ROOT = Path(__file__).resolve().parents[2]
HW = data.builtin_dir("hardware")


@pytest.fixture(scope="session")
def catalog() -> Catalog:
    return load_catalog()


@pytest.fixture(scope="session")
def desk_cfg(catalog) -> HardwareConfig:
    return load_hardware(HW / "desk_arm.toml", catalog)


@pytest.fixture(scope="session")
def planar_cfg(catalog) -> HardwareConfig:
    return load_hardware(HW / "planar3.toml", catalog)


def sim_for(cfg: HardwareConfig, **kw) -> SimBus:
    """A sim bus with exactly the file's servos, resting at their zero ticks."""
    servos = [SimServo(s.id, s.model, position=float(s.zero_tick)) for s in cfg.servos]
    return SimBus(servos, baud=cfg.bus.baud, **kw)


@pytest.fixture
def serve() -> Iterator[Callable[[SimBus], str]]:
    """``port = serve(bus)``: serve a bus on a pty for the rest of the test."""
    stack = []

    def start(bus: SimBus) -> str:
        cm = bus.serve_pty()
        stack.append(cm)
        return cm.__enter__()

    yield start
    for cm in reversed(stack):
        cm.__exit__(None, None, None)


#: The least time any :func:`wait_for` waits before it fails [s]. A wait returns as soon as its
#: condition holds, so a long deadline costs a passing test nothing; the short ones (5 s for a
#: stream's first cycles) failed beside two CPU hogs and two suites (load 20 on 2 cores).
MIN_WAIT_S = 30.0


def wait_for(cond: Callable[[], bool], timeout: float = 5.0, what: str = "condition", *,
             at_least: float = MIN_WAIT_S) -> None:
    """Poll ``cond`` until it holds; fail after ``timeout`` [s], or ``at_least`` if longer (a
    caller that retries on failure, and so wants the short wait, passes ``at_least=0``)."""
    timeout = max(float(timeout), at_least)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.005)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")

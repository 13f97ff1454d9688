"""Fixtures: simulated buses, served over a pty to the real dynamixel-sdk, or in process."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from simbus_fixtures import Sdk, WaitingPort, make_bus

from sim import SimBus


@pytest.fixture
def bus() -> SimBus:
    return make_bus()


@pytest.fixture
def pty_sdk(bus: SimBus) -> Iterator[Sdk]:
    with bus.serve_pty() as path:
        port = WaitingPort(path)
        assert port.openPort()
        assert port.setBaudRate(1_000_000)
        try:
            yield Sdk(bus, port)
        finally:
            port.closePort()


@pytest.fixture
def inproc_sdk(bus: SimBus) -> Sdk:
    port = bus.in_process_port()
    assert port.openPort()
    return Sdk(bus, port)

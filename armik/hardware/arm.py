"""An arm of Dynamixel servos described by a hardware file: connect, configure, move, make safe.

Use it as a context manager: leaving the ``with`` block (normally, by an exception or Ctrl-C)
switches torque off on every servo, unless ``hold=True``. Holding keeps the servos powered in
place: an arm without brakes falls when torque goes off, so a user who cannot catch it asks for
``--hold``; the Bus Watchdog is then switched off so the servos keep holding after armik exits.

``connect()`` pings every ID, checks each model number against the file, writes configuration
only where the servo's value differs (EEPROM only with torque off), and refuses to start if a
servo rests outside its limits. ``enable()`` sets Goal Position = Present Position before torque
goes on (no jump) and arms the Bus Watchdog. Goals go through :class:`SafetyGate` in
:meth:`send_ticks`; everything here is in ticks, the stream converts radians.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import numpy as np

from armik.errors import (
    ArmikError,
    BusError,
    ConfigError,
    CorruptPacket,
    LimitViolation,
    ServoTimeout,
)
from armik.hardware.bus import Bus, SyncRead, common_specs
from armik.hardware.config import HardwareConfig
from armik.hardware.convert import TickMap
from armik.hardware.registers import Catalog, ControlTable, Register
from armik.hardware.safety import SafetyGate, max_step_ticks

log = logging.getLogger(__name__)

POSITION_MODE = 3
CONNECT_PATIENCE_S = 1.0  # [s] a servo silent at connect is asked again for this long
CONNECT_ROUNDS = 3  # ... and at least this many times in all, however long the rounds took
#: Tolerance [tick] on "present position inside the limits" at connect (about 2 deg).
START_TOLERANCE = 23


@dataclass(frozen=True)
class Health:
    """Slow-changing servo readings: ``load`` raw (Present Current, about 2.69 mA per unit on
    an XM430, or Present Load [0.1 %] on an XL430),
    ``voltage_v`` [V], ``temperature_c`` [degC]."""

    load: int
    voltage_v: float
    temperature_c: float


class Arm:
    """The servos of one hardware file on one port. Construct, then ``with arm: ...``."""

    def __init__(
        self,
        config: HardwareConfig,
        catalog: Catalog,
        *,
        port: str | None = None,
        hold: bool = False,
        retries: int = 2,
        check_limits: bool = True,
        handler: Any = None,
    ) -> None:
        self.config = config
        self.hold = hold
        self.check_limits = check_limits
        self.port = port if port is not None else config.bus.port
        if not self.port:
            raise ConfigError(
                "no port given", path=config.path, field="bus.port",
                hint="pass --port /dev/ttyUSB0, or leave it empty to use the simulated bus",
            )
        self.servos = config.servos
        self.ids = tuple(s.id for s in self.servos)
        self.tables: dict[int, ControlTable] = {s.id: catalog.get(s.model) for s in self.servos}
        self.bus = Bus(
            self.port, config.bus.baud, tables=self.tables,
            names={s.id: s.joint for s in self.servos}, catalog=catalog, retries=retries,
            handler=handler,
        )
        self.tick_map = TickMap.of(
            [s.zero_tick for s in self.servos],
            [s.direction for s in self.servos],
            [s.ticks_per_unit(self.tables[s.id].ticks_per_rev) for s in self.servos],
        )
        lower, upper = self.tick_map.tick_bounds(
            np.array([s.lower for s in self.servos]), np.array([s.upper for s in self.servos])
        )
        self.period_s = 1.0 / config.bus.stream_hz
        speed = self.tick_map.tick_velocity(np.array([s.max_velocity for s in self.servos]))
        self.gate = SafetyGate.of(lower, upper, max_step_ticks(speed, self.period_s))
        self.torque_on = False
        self.connected = False

    # ------------------------------------------------------------------ lifecycle

    def __enter__(self) -> Arm:
        self.connect()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.shutdown()

    def connect(self) -> None:
        """Open the port, check and configure every servo (torque stays off)."""
        self.bus.open()
        try:
            self._check_models()
            for s in self.servos:
                self._configure(s.id)
            present = self.read_positions()
            inside = self.gate.inside(present, START_TOLERANCE)
            if not self.check_limits:  # calibration: the zero ticks are about to change
                inside[:] = True
            for k in np.flatnonzero(~inside):
                s = self.servos[k]
                q = float(self.tick_map.to_q(present)[k])
                f, unit = (1.0, "m") if s.prismatic else (180.0 / np.pi, "deg")
                raise LimitViolation(
                    f"servo {s.id} ({s.joint}) rests at", q * f, s.lower * f, s.upper * f,
                    unit=unit,
                    hint="move it inside its limits by hand (torque is off) and start again",
                )
            self.connected = True
        except BaseException:
            self.shutdown()
            raise

    def shutdown(self) -> None:
        """Torque off on every servo (unless holding), watchdog off, port closed. Never raises
        for a servo that cannot be reached: the others are still made safe."""
        if not self.bus.is_open:
            return
        with _DeferredSigint():
            problems: list[str] = []
            try:
                if not self.hold:
                    self._broadcast_torque(False)
                for sid in self.ids:
                    try:
                        if not self.hold:
                            self.bus.write(sid, Register.TORQUE_ENABLE, 0, ignore_alert=True)
                        self.bus.write(sid, Register.BUS_WATCHDOG, 0, ignore_alert=True)
                    except ArmikError as err:
                        problems.append(f"servo {sid}: {err}")
            except ArmikError as err:  # the port itself is gone
                problems.append(str(err))
            finally:
                self.torque_on = False if not self.hold else self.torque_on
                self.connected = False
                self.bus.close()
            for p in problems:
                log.warning("while making the arm safe: %s", p)

    # ------------------------------------------------------------------ connect steps

    def _check_models(self) -> None:
        missing: list[int] = []
        answered: list[int] = []
        by_id = {s.id: s for s in self.servos}
        pending = list(by_id)
        deadline = time.monotonic() + CONNECT_PATIENCE_S
        rounds = 0
        while True:
            rounds += 1
            for sid in pending:
                try:
                    number = self.bus.ping(sid)
                except ServoTimeout:
                    missing.append(sid)
                    continue
                answered.append(sid)
                self._check_model_number(by_id[sid], number)
            # rounds too: one silent servo's retries can take the whole second (a pty's replies
            # get 250 ms each), and then it was named missing without being asked again
            if not missing or (time.monotonic() >= deadline and rounds >= CONNECT_ROUNDS):
                break
            # a servo still booting, or a reply lost on a busy host: ask the silent ones again
            time.sleep(0.1)
            pending, missing = missing, []
        answered.sort()
        baud = self.config.bus.baud
        if missing and not answered:
            raise ServoTimeout(
                f"no servo answered at {baud} baud on {self.port} (tried IDs "
                f"{', '.join(map(str, missing))}); check power and wiring; "
                "'armik scan --all-bauds' finds them at any baud"
            )
        if missing:
            names = ", ".join(f"{sid} ({self.bus.ctx.names[sid]})" for sid in missing)
            raise ServoTimeout(
                f"servo {names} did not answer a ping at {baud} baud on {self.port}; servos "
                f"{', '.join(map(str, answered))} did; check its cable and ID ('armik scan')",
                servo_id=missing[0],
            )

    def _check_model_number(self, s: Any, number: int) -> None:
        table = self.tables[s.id]
        if number != table.number:
            raise BusError(
                f"servo {s.id} ({s.joint}) is a {self.bus.catalog.name_of(number)} "  # type: ignore[union-attr]
                f"(model number {number}) but {self._file()} says {table.name} (model number "
                f"{table.number}); fix the model in the file or check the servo's ID"
            )

    def rejoin(self, sid: int) -> None:
        """A servo that answers again after it stopped (a loose cable, or a power cycle that
        reset its RAM): torque off, its fired watchdog cleared, its configuration written
        again. The stream then enables every servo from where it stands."""
        self.bus.write(sid, Register.TORQUE_ENABLE, 0, ignore_alert=True)
        self._configure(sid)

    def _file(self) -> str:
        return str(self.config.path) if self.config.path else "the hardware file"

    def _desired(self, index: int) -> dict[Register, int]:
        return {
            Register.RETURN_DELAY_TIME: self.config.bus.return_delay_units,
            Register.OPERATING_MODE: POSITION_MODE,
            Register.DRIVE_MODE: 0,  # direction is applied in software (TickMap)
            Register.MIN_POSITION_LIMIT: int(self.gate.lower[index]),
            Register.MAX_POSITION_LIMIT: int(self.gate.upper[index]),
        }

    def _configure(self, sid: int) -> None:
        """EEPROM only where it differs, and only with torque off; then RAM settings."""
        index = self.ids.index(sid)
        table = self.tables[sid]
        self.bus.write(sid, Register.BUS_WATCHDOG, 0)  # also clears a fired watchdog
        wanted = {r: v for r, v in self._desired(index).items() if table.has(r)}
        current = {r: self.bus.read(sid, r) for r in wanted}
        differ = {r: v for r, v in wanted.items() if current[r] != v}
        if differ:
            if self.bus.read(sid, Register.TORQUE_ENABLE):
                log.warning("servo %d: switching torque off to write its EEPROM", sid)
                self.bus.write(sid, Register.TORQUE_ENABLE, 0)
            for reg, value in differ.items():
                log.info("servo %d: %s %d -> %d", sid, reg.value, current[reg], value)
                self.bus.write(sid, reg, value)
        s = self.servos[index]
        self.bus.write(sid, Register.PROFILE_VELOCITY, s.profile_velocity)
        self.bus.write(sid, Register.PROFILE_ACCELERATION, s.profile_acceleration)

    # ------------------------------------------------------------------ I/O

    def read_positions(self) -> np.ndarray:
        """Present Position of every servo [tick]; a timeout or corrupt reply is retried (bounded
        by the bus's retries), then raised. Never returns placeholder values."""
        for attempt in range(self.bus.retries + 1):
            result, start, specs = self.bus.sync_read_registers([Register.PRESENT_POSITION],
                                                                self.ids)
            retryable = all(isinstance(e, ServoTimeout | CorruptPacket)
                            for e in result.failures.values())
            if result.ok or not retryable or attempt == self.bus.retries:
                break
        raise_first(result)
        spec = specs[Register.PRESENT_POSITION]
        return np.array([result.value(i, start, spec) for i in self.ids], dtype=np.int64)

    def enable(self, present: np.ndarray | None = None) -> np.ndarray:
        """Torque on without a jump: Goal Position = Present Position first. Arms the watchdog.
        Returns the present positions [tick] (the first "previous goal" of the stream)."""
        ticks = self.read_positions() if present is None else present
        ticks = np.clip(ticks, self.gate.lower, self.gate.upper)
        spec = common_specs(self.bus, [Register.GOAL_POSITION], self.ids)[Register.GOAL_POSITION]
        self.bus.sync_write(spec, dict(zip(self.ids, ticks.tolist())))
        for sid in self.ids:
            self.bus.write(sid, Register.TORQUE_ENABLE, 1)
        self.torque_on = True
        units = self.config.bus.watchdog_units
        if units and not self.hold:
            for sid in self.ids:
                self.bus.write(sid, Register.BUS_WATCHDOG, units)
        return ticks

    @property
    def watchdog_armed(self) -> bool:
        """True while the servos' Bus Watchdog should be running: torque on, not holding, and
        the hardware file sets a watchdog time (``watchdog_units`` > 0)."""
        return self.torque_on and not self.hold and self.config.bus.watchdog_units > 0

    def watchdog_tripped(self) -> list[int]:
        """IDs whose Bus Watchdog fired (it reads -1 then). Servos that did not answer are left
        to the stream's position read, which reports them."""
        return self.watchdog_check()[0]

    def watchdog_check(self) -> tuple[list[int], list[int]]:
        """``(fired, reset)``: IDs whose Bus Watchdog fired (it reads -1), and IDs where it reads
        0 although it was armed: the servo lost power for a moment (a power cycle resets RAM:
        torque off, watchdog 0) too briefly for the stream to miss it. One sync read; servos
        that did not answer are left to the stream's position read."""
        spec = common_specs(self.bus, [Register.BUS_WATCHDOG], self.ids)[Register.BUS_WATCHDOG]
        result = self.bus.sync_read(spec.address, spec.size, self.ids, "checking the Bus Watchdog")
        full = (1 << (8 * spec.size)) - 1  # -1 in an unsigned register
        values = {i: result.value(i, spec.address, spec) for i in self.ids if i in result.data}
        fired = [i for i, v in values.items() if v == full]
        reset = [i for i, v in values.items() if v == 0 and self.watchdog_armed]
        return fired, reset

    def rearm_watchdog(
        self, tripped: list[int], previous: np.ndarray, present: np.ndarray
    ) -> np.ndarray:
        """Clear and re-arm the watchdog of ``tripped`` servos. Their new goal is where they
        stopped, passed through the gate from the previous goal (so even this goal respects
        the step bound). ``present`` [tick] is the stream's latest reading (a fresh read could
        fail on an unrelated lost servo). Returns the goals written, the new "previous goal"."""
        for sid in tripped:
            self.bus.write(sid, Register.BUS_WATCHDOG, 0)
        prev = np.asarray(previous, dtype=np.int64)
        target = prev.astype(np.float64)
        for sid in tripped:
            k = self.ids.index(sid)
            target[k] = float(present[k])
        out = self.send_ticks(target, prev)
        for sid in tripped:
            self.bus.write(sid, Register.BUS_WATCHDOG, self.config.bus.watchdog_units)
        return out

    def disable(self, *, skip: tuple[int, ...] = ()) -> None:
        """Torque off now (one broadcast packet first, then confirmed per servo). ``skip``: IDs
        known to be unreachable (they still get the broadcast)."""
        self._broadcast_torque(False)
        errors = []
        for sid in self.ids:
            if sid in skip:
                continue
            try:
                self.bus.write(sid, Register.TORQUE_ENABLE, 0, ignore_alert=True)
            except ArmikError as err:
                errors.append(err)
        self.torque_on = False
        if errors:
            raise errors[0]

    def _broadcast_torque(self, on: bool) -> None:
        spec = common_specs(self.bus, [Register.TORQUE_ENABLE], self.ids)[Register.TORQUE_ENABLE]
        self.bus.sync_write(spec, {sid: int(on) for sid in self.ids})

    def send_ticks(self, goal: np.ndarray, previous: np.ndarray,
                   max_step: np.ndarray | None = None) -> np.ndarray:
        """Gate ``goal`` [tick] against ``previous`` and sync-write it; returns what was sent."""
        out = self.gate.apply(goal, previous, max_step)
        spec = common_specs(self.bus, [Register.GOAL_POSITION], self.ids)[Register.GOAL_POSITION]
        self.bus.sync_write(spec, dict(zip(self.ids, out.tolist())))
        return out


def raise_first(result: SyncRead) -> None:
    """Raise the error of the first servo that failed in ``result``; nothing if all answered."""
    if result.failures:
        raise next(iter(result.failures.values()))


class _DeferredSigint:
    """Hold a Ctrl-C that arrives during shutdown until the servos are safe (main thread only)."""

    def __enter__(self) -> None:
        self._pending = False
        self._old = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum: int, frame: object) -> None:
                self._pending = True
            self._old = signal.signal(signal.SIGINT, handler)

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            if self._pending:
                raise KeyboardInterrupt

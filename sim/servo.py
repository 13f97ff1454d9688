"""SimServo: one X-series servo's control table memory, EEPROM/RAM rules and motion.

Time is passed in (``advance(t)`` with t in seconds of bus time); the servo never reads a clock.
Positions are in ticks in the *register frame* (what Present Position reports):
``present = actual + Homing Offset``, where ``actual`` already includes the Drive Mode reverse
flip.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable
from contextlib import AbstractContextManager

from sim import control_table as ct
from sim import motion
from sim.memory import decode, encode, layout_for, pack_h, pack_i, unpack_i
from sim.protocol import ErrorCode
from sim.registers import (
    EEPROM_END,
    READ_ONLY,
    SIGNED,
    DriveMode,
    HardwareError,
    OperatingMode,
    Reg,
    model_info,
)

POSITION_MODES = (
    OperatingMode.POSITION,
    OperatingMode.EXTENDED_POSITION,
    OperatingMode.CURRENT_BASED_POSITION,
)
REQUIRED = (
    Reg.ID, Reg.BAUD_RATE, Reg.RETURN_DELAY_TIME, Reg.STATUS_RETURN_LEVEL, Reg.TORQUE_ENABLE,
    Reg.OPERATING_MODE, Reg.DRIVE_MODE, Reg.HOMING_OFFSET, Reg.GOAL_POSITION,
    Reg.PRESENT_POSITION, Reg.PRESENT_VELOCITY, Reg.MOVING, Reg.MOVING_STATUS,
    Reg.MOVING_THRESHOLD, Reg.REALTIME_TICK, Reg.POSITION_TRAJECTORY, Reg.VELOCITY_TRAJECTORY,
    Reg.HARDWARE_ERROR_STATUS, Reg.BUS_WATCHDOG,
)
GOAL_ITEMS = ("Goal Position", "Goal Velocity", "Goal Current", "Goal PWM")
WATCHDOG_TRIPPED = 0xFF  # Bus Watchdog reads -1 after it fired
WATCHDOG_UNIT_S = 0.020
TIME_BASED = int(DriveMode.TIME_BASED)  # plain ints: IntFlag arithmetic is slow on hot paths
MAX_READ = 1024 - 11  # data bytes in the largest status packet the SDK accepts


@functools.lru_cache(maxsize=64)
def _table(model: str) -> ct.ControlTable:
    """The SDK's read-only data file, parsed once per model."""
    return ct.load(model)


class SimServo:
    """A simulated servo. ``position`` is the initial Present Position [ticks]."""

    def __init__(
        self,
        servo_id: int,
        model: str = "XM430-W350",
        *,
        position: float = 2048.0,
        table: ct.ControlTable | None = None,
    ) -> None:
        if not 0 <= servo_id <= 252:
            raise ValueError(f"servo ID {servo_id} out of range 0..252")
        self.table = table if table is not None else _table(model)
        self.model = self.table.model
        self.info = model_info(self.model)
        self.layout = layout_for(self.table)
        self._items, self._spec = self.layout.items, self.layout.spec
        self._indirect, self._size = self.layout.indirect, self.layout.size
        self._owner_of = self.layout.owner_of
        missing = [r.value for r in REQUIRED if r.value not in self._items]
        if missing:
            raise ValueError(f"{self.model}: not an X-series control table (no "
                             f"{', '.join(missing)}); sim supports X-series models")
        at = {n: it.address for n, it in self._items.items()}
        self._a_id, self._a_baud, self._a_rdt = at["ID"], at["Baud Rate"], at["Return Delay Time"]
        self._a_srl, self._a_torque = at["Status Return Level"], at["Torque Enable"]
        self._a_mode, self._a_drive = at["Operating Mode"], at["Drive Mode"]
        self._a_homing, self._a_goal = at["Homing Offset"], at["Goal Position"]
        self._a_present, self._a_velocity = at["Present Position"], at["Present Velocity"]
        self._a_moving, self._a_status = at["Moving"], at["Moving Status"]
        self._a_threshold, self._a_tick = at["Moving Threshold"], at["Realtime Tick"]
        self._a_ptraj, self._a_vtraj = at["Position Trajectory"], at["Velocity Trajectory"]
        self._a_hwerr, self._a_watchdog = at["Hardware Error Status"], at["Bus Watchdog"]
        self._a_protocol = at.get("Protocol Type")
        self._a_profile_v, self._a_profile_a = at["Profile Velocity"], at["Profile Acceleration"]
        self._a_vlimit, self._a_shutdown = at["Velocity Limit"], at["Shutdown"]
        self._a_min_pos, self._a_max_pos = at["Min Position Limit"], at["Max Position Limit"]
        self.mem = bytearray(self._size)
        self.registered: tuple[int, bytes] | None = None
        self._guard: Callable[[], AbstractContextManager[object]] = contextlib.nullcontext
        self._t = 0.0
        self._pos = float(position)  # actual position in the register frame, without homing
        self._vel = 0.0  # [ticks/s]
        self._traj: motion.Trajectory | None = None
        self._target_velocity = 0.0  # velocity mode [ticks/s]
        self._hw_error = 0
        self._last_rx = 0.0
        self._temperature = self.info.defaults.get("Present Temperature", 28)  # [degC]
        self._voltage = self.info.nominal_voltage  # [0.1 V]
        self.factory_reset(0xFF, keep_id=servo_id)

    # ------------------------------------------------------------------ registers (raw)
    def _item(self, name: str | Reg) -> ct.Item:
        it = self._items.get(name)
        if it is None:
            return self.table.item(str(getattr(name, "value", name)))  # KeyError, suggestions
        return it

    def has(self, name: str | Reg) -> bool:
        """True if this model's control table has the item ``name``."""
        return name in self._items

    def get(self, name: str | Reg) -> int:
        """The item's raw value as stored (no side effects, no clock); KeyError with
        suggestions if the model has no such item."""
        spec = self._spec.get(name)
        if spec is None:
            self._item(name)
            return 0  # pragma: no cover - _item raised
        a, n, signed = spec
        return int.from_bytes(self.mem[a : a + n], "little", signed=signed)

    def set(self, name: str | Reg, value: int) -> None:
        """Store a raw value, wrapped to the item's width, bypassing the write rules; an
        item the model lacks is ignored."""
        spec = self._spec.get(name)
        if spec is not None:
            a, n, _ = spec
            self.mem[a : a + n] = (int(value) & ((1 << (8 * n)) - 1)).to_bytes(n, "little")

    @property
    def servo_id(self) -> int:
        """The ID (register 7) the servo answers to now."""
        return self.mem[self._a_id]

    @property
    def baud_index(self) -> int:
        """Baud Rate register (8): the index into the model's baud table, not [baud]."""
        return self.mem[self._a_baud]

    @property
    def return_delay_s(self) -> float:
        """Return Delay Time (9) as a delay [s]: 2 us per unit."""
        return self.mem[self._a_rdt] * 2e-6

    @property
    def status_return_level(self) -> int:
        """Status Return Level (68): 0 = ping only, 1 = reads too, 2 = every
        instruction gets a status packet."""
        return self.mem[self._a_srl]

    @property
    def protocol(self) -> int:
        """Protocol Type (13): 1 or 2."""
        return self.mem[self._a_protocol] if self._a_protocol is not None else 2

    @property
    def torque_on(self) -> bool:
        """True while Torque Enable (64) is 1."""
        return self.mem[self._a_torque] == 1

    @property
    def hardware_error(self) -> int:
        """The Hardware Error Status bits (:class:`sim.registers.HardwareError`) latched
        now; 0 = healthy."""
        return self._hw_error

    @property
    def mode(self) -> int:
        """Operating Mode (11), an :class:`sim.registers.OperatingMode` value."""
        return self.mem[self._a_mode]

    @property
    def drive_mode(self) -> int:
        """Drive Mode (10) bits (:class:`sim.registers.DriveMode`: reverse, time-based)."""
        return self.mem[self._a_drive]

    def share_lock(self, guard: Callable[[], AbstractContextManager[object]]) -> None:
        """Run every introspection call (``read_register``, ``move_by_hand``, ...) inside
        ``guard()``: the bus passes its lock, which also brings bus time up to its clock."""
        self._guard = guard

    # ------------------------------------------------------------------ public introspection
    def read_register(self, name: str | Reg) -> int:
        """The register's current value (signed items decoded as two's complement)."""
        with self._guard():
            self._refresh()
            return self.get(name)

    def write_register(self, name: str | Reg, value: int) -> None:
        """Set a register directly, bypassing access rules (test setup, e.g. EEPROM)."""
        with self._guard():
            self._apply(self._item(name).address, encode(value, self._item(name).size))

    def move_by_hand(self, ticks: float) -> None:
        """Turn the horn by ``ticks`` in the register frame; only possible with torque off."""
        with self._guard():
            if self.torque_on:
                raise RuntimeError(
                    f"servo {self.servo_id}: torque is on, it holds its position; "
                    "write Torque Enable = 0 first"
                )
            self._pos += float(ticks)
            self._refresh()

    @property
    def position(self) -> float:
        """Present position [ticks, register frame], not rounded."""
        with self._guard():
            return self._pos + self.get(Reg.HOMING_OFFSET)

    @property
    def shaft_position(self) -> float:
        """Physical horn angle [ticks, CCW seen from the horn], ignoring Drive Mode reverse and
        Homing Offset: what a protractor on the horn would show."""
        with self._guard():
            return -self._pos if self.drive_mode & DriveMode.REVERSE else self._pos

    def set_temperature(self, celsius: int) -> None:
        """Present Temperature [degC]; above the Temperature Limit the overheating bit is
        raised. It is physical: a Reboot keeps it (and re-raises the error if still hot)."""
        with self._guard():
            self._temperature = int(celsius)
            self._check_health()

    def set_input_voltage(self, volts: float) -> None:
        """Present Input Voltage [V]; outside the voltage limits the input-voltage bit is
        raised. Kept across Reboot, like the temperature."""
        with self._guard():
            self._voltage = round(volts * 10)
            self._check_health()

    def _check_health(self) -> None:
        self.set(Reg.PRESENT_TEMPERATURE, self._temperature)
        self.set(Reg.PRESENT_INPUT_VOLTAGE, self._voltage)
        bits = 0
        if self._temperature > self.get(Reg.TEMPERATURE_LIMIT):
            bits |= HardwareError.OVERHEATING
        lo, hi = self.get(Reg.MIN_VOLTAGE_LIMIT), self.get(Reg.MAX_VOLTAGE_LIMIT)
        if not lo <= self._voltage <= hi:
            bits |= HardwareError.INPUT_VOLTAGE
        if bits:
            self.raise_hardware_error(bits)

    def raise_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status bits; bits also in Shutdown switch torque off.

        Only Reboot clears them (the alert bit is set in every status packet meanwhile)."""
        self._hw_error |= int(bits) & 0xFF
        self.set(Reg.HARDWARE_ERROR_STATUS, self._hw_error)
        if self._hw_error & self.get(Reg.SHUTDOWN):
            self._torque_off()

    # ------------------------------------------------------------------ lifecycle
    def factory_reset(self, option: int = 0xFF, keep_id: int | None = None) -> None:
        """Factory Reset: 0xFF all, 0x01 all but ID, 0x02 all but ID and Baud Rate."""
        old_id = keep_id if keep_id is not None else self.servo_id
        old_baud = self.baud_index
        if any(self.mem) and self.drive_mode & DriveMode.REVERSE:
            self._pos = -self._pos  # Drive Mode goes back to normal: the reading flips
        self.mem[:] = bytes(self._size)
        for name, value in self.info.defaults.items():
            self.set(name, value)
        self.set(Reg.MODEL_NUMBER, self.table.model_number)
        if option in (0x01, 0x02) or keep_id is not None:
            self.set(Reg.ID, old_id)
        if option == 0x02:
            self.set(Reg.BAUD_RATE, old_baud)
        self.reboot()

    def reboot(self) -> None:
        """RAM to defaults, EEPROM kept, hardware errors cleared, position within one turn."""
        for name, value in self.info.defaults.items():
            it = self._items.get(name)
            if it is not None and it.address >= EEPROM_END:
                self.set(name, value)
        for it in self._items.values():
            if it.address >= EEPROM_END and it.name not in self.info.defaults:
                self.mem[it.address : it.address + it.size] = bytes(it.size)
        for data_addr, pointer in self._indirect.items():
            pack_h(self.mem, pointer, data_addr)  # e-Manual default: each points at itself
        self._hw_error = 0
        self.registered = None
        self._traj = None
        self._vel = 0.0
        self._target_velocity = 0.0
        homing = self.get(Reg.HOMING_OFFSET)
        if self.mode != OperatingMode.EXTENDED_POSITION:
            self._pos = float(math.fmod(self._pos, 4096.0) % 4096.0)
        if self.has(Reg.GOAL_PWM):
            self.set(Reg.GOAL_PWM, self.get(Reg.PWM_LIMIT))
        if self.has(Reg.GOAL_CURRENT) and self.has(Reg.CURRENT_LIMIT):
            self.set(Reg.GOAL_CURRENT, self.get(Reg.CURRENT_LIMIT))
        self.set(Reg.GOAL_POSITION, round(self._pos + homing))
        self._last_rx = self._t
        self._check_health()
        self._refresh()

    def clear_multi_turn(self) -> ErrorCode:
        """Clear instruction (option 0x01): Present Position back within one turn.

        The e-Manual (Protocol 2.0, Clear): it "can only be applied when DYNAMIXEL is stopped";
        in motion the status carries Result Fail. Stopped = Moving (122) reads 0, i.e.
        |Present Velocity| <= Moving Threshold, the register that says "movement detected".
        The fold is a whole number of turns, taken off Goal Position too (and off a profile
        still creeping in below the threshold), so nothing moves because of it."""
        self._refresh()
        if self.mem[self._a_moving]:
            return ErrorCode.RESULT_FAIL
        folded = float(math.fmod(self._pos, 4096.0) % 4096.0)
        shift = round(self._pos - folded)  # whole turns [ticks]
        if shift:
            self._pos -= shift
            if self._traj is not None:
                self._traj = self._traj.shifted(-shift)
            self.set(Reg.GOAL_POSITION, self.get(Reg.GOAL_POSITION) - shift)
        self._refresh()
        return ErrorCode.NONE

    # ------------------------------------------------------------------ time
    def note_packet(self, t: float) -> None:
        """A packet for this servo arrived (feeds the Bus Watchdog)."""
        self._last_rx = t

    def advance(self, t: float, seen_quiet: float = math.inf) -> None:
        """Move simulated time forward to ``t`` [s]. The Bus Watchdog fires only for silence
        seen: its trip time must be at or before ``seen_quiet``, the bus time up to which the
        transport saw no byte waiting (a real servo hears every byte when it is sent; a sim
        that was not scheduled reads them late and must not take that for a silent host)."""
        if t <= self._t:
            return
        wd = self.mem[self._a_watchdog]
        if 0 < wd < WATCHDOG_TRIPPED and self.torque_on:
            trip = self._last_rx + wd * WATCHDOG_UNIT_S
            if trip < t and trip <= seen_quiet:
                self._integrate(max(trip, self._t))
                self._stop()
                self.set(Reg.BUS_WATCHDOG, WATCHDOG_TRIPPED)
        self._integrate(t)

    def _integrate(self, t: float) -> None:
        dt = t - self._t
        if dt <= 0.0:
            return
        mem = self.mem
        torque, mode, traj = mem[self._a_torque] == 1, mem[self._a_mode], self._traj
        if torque and mode in POSITION_MODES and traj is not None:
            self._pos, self._vel = traj.at(t)
            self._pos -= unpack_i(mem, self._a_homing)[0]
            if t >= traj.t_end:
                self._traj = None
                self._vel = 0.0
        elif torque and mode == OperatingMode.VELOCITY:
            self._pos, self._vel = _ramp(self._pos, self._vel, self._target_velocity,
                                         self._accel_limit(), dt)
        else:
            self._vel = 0.0
        self._t = t

    def _accel_limit(self) -> float:
        a = self.get(Reg.PROFILE_ACCELERATION)
        return motion.acceleration_unit_to_ticks(a) if a > 0 else math.inf

    def _stop(self) -> None:
        self._traj = None
        self._vel = 0.0
        self._target_velocity = 0.0

    def lose_power(self) -> None:
        """Power gone (unplugged): torque off, motion stopped where it is."""
        self._torque_off()

    def _torque_off(self) -> None:
        self.set(Reg.TORQUE_ENABLE, 0)
        self._stop()

    def _refresh(self) -> None:
        """Write the derived registers (present state) into memory before a read."""
        mem = self.mem
        homing = unpack_i(mem, self._a_homing)[0]
        present = self._pos + homing
        velocity = round(motion.ticks_to_velocity_unit(self._vel))
        pack_i(mem, self._a_present, round(present))
        pack_i(mem, self._a_velocity, velocity)
        traj = self._traj
        # e-Manual: Moving = 1 while |Present Velocity| > Moving Threshold (0.229 rpm units)
        mem[self._a_moving] = 1 if abs(velocity) > unpack_i(mem, self._a_threshold)[0] else 0
        status = 0
        if mem[self._a_mode] in POSITION_MODES and abs(
            unpack_i(mem, self._a_goal)[0] - present
        ) <= unpack_i(mem, self._a_threshold)[0]:
            status |= 0x01
        if traj is not None:
            status |= 0x02 | (int(traj.kind) << 4)
            pack_i(mem, self._a_ptraj, round(present))
            pack_i(mem, self._a_vtraj, velocity)
        mem[self._a_status] = status
        pack_h(mem, self._a_tick, int(self._t * 1000) % 32768)
        mem[self._a_hwerr] = self._hw_error

    # ------------------------------------------------------------------ instructions
    def read(self, address: int, length: int) -> tuple[ErrorCode, bytes]:
        """Read instruction: (error, data); data is zero-filled when the range is invalid."""
        if length < 0 or address < 0 or address + length > self._size:
            # zero-filled so the SDK's readNByte never indexes an empty list; a length whose
            # status could not fit the SDK's 1024-byte packet gets no data at all
            return ErrorCode.ACCESS, bytes(length if 0 <= length <= MAX_READ else 0)
        self._refresh()
        return ErrorCode.NONE, self.layout.read(self.mem, address, length)

    def check_write(self, address: int, data: bytes) -> ErrorCode:
        """What a Write of ``data`` at ``address`` would answer (nothing is changed)."""
        end = address + len(data)
        if not data or address < 0 or end > self._size:
            return ErrorCode.ACCESS
        a = address
        while a < end:
            it = self._owner_of[a]
            if it is None:
                return ErrorCode.ACCESS
            if it.address < address or it.address + it.size > end:
                return ErrorCode.DATA_LENGTH
            if it.name in READ_ONLY:
                return ErrorCode.ACCESS
            if it.address < EEPROM_END and self.torque_on:
                return ErrorCode.ACCESS
            value = decode(data[it.address - address : it.address - address + it.size],
                            it.name in SIGNED)
            err = self._check_value(it.name, value)
            if err:
                return err
            a = it.address + it.size
        return ErrorCode.NONE

    def _check_value(self, name: str, value: int) -> ErrorCode:
        rng = self.info.ranges.get(name)
        if rng is None and name.startswith("Indirect Address"):
            rng = (EEPROM_END, self._size - 1)
        if rng is not None and not rng[0] <= value <= rng[1]:
            return ErrorCode.DATA_RANGE
        if name == "Operating Mode" and value not in self.info.operating_modes:
            return ErrorCode.DATA_RANGE
        if name == "Drive Mode" and value & ~0x0D:
            return ErrorCode.DATA_RANGE
        mem = self.mem
        if name in GOAL_ITEMS and mem[self._a_watchdog] == WATCHDOG_TRIPPED:
            return ErrorCode.DATA_RANGE
        if name == "Goal Position":
            if mem[self._a_mode] == OperatingMode.POSITION and not (
                unpack_i(mem, self._a_min_pos)[0] <= value <= unpack_i(mem, self._a_max_pos)[0]
            ):
                return ErrorCode.DATA_LIMIT
            return ErrorCode.NONE
        if name == "Goal Velocity" and abs(value) > self.get(Reg.VELOCITY_LIMIT):
            return ErrorCode.DATA_LIMIT
        if name == "Goal PWM" and abs(value) > self.get(Reg.PWM_LIMIT):
            return ErrorCode.DATA_LIMIT
        if name == "Goal Current" and self.has(Reg.CURRENT_LIMIT) and abs(value) > self.get(
            Reg.CURRENT_LIMIT
        ):
            return ErrorCode.DATA_LIMIT
        return ErrorCode.NONE

    def write(self, address: int, data: bytes) -> ErrorCode:
        """Write instruction: validate everything, then apply atomically."""
        segments = self.layout.segments(self.mem, address, data)
        for a, d in segments:
            err = self.check_write(a, d)
            if err != ErrorCode.NONE:
                return err
        for a, d in segments:
            self._apply(a, d)
        return ErrorCode.NONE

    def _apply(self, address: int, data: bytes) -> None:
        mem = self.mem
        if address == self._a_goal and len(data) == 4 and mem[self._a_torque] == 1:
            # the streaming case, Goal Position alone with torque on: the general path below
            # would do the same (no other item changes; the torque-by-goal bit is moot)
            mem[address : address + 4] = data
            if mem[self._a_mode] in POSITION_MODES:
                self._plan(unpack_i(mem, address)[0])
            return
        names = {it.name for a in range(address, address + len(data))
                 if (it := self._owner_of[a]) is not None}
        was_torque = self.torque_on
        old_drive = self.drive_mode
        self.mem[address : address + len(data)] = data
        if "Drive Mode" in names and (old_drive ^ self.drive_mode) & DriveMode.REVERSE:
            self._pos = -self._pos
            if self.mode != OperatingMode.EXTENDED_POSITION:
                self._pos %= 4096.0
        if "Torque Enable" in names:
            if self.torque_on and self._hw_error & self.get(Reg.SHUTDOWN):
                self.set(Reg.TORQUE_ENABLE, 0)  # shutdown: torque stays off until Reboot
            elif self.torque_on and not was_torque:
                if self.mode == OperatingMode.POSITION:
                    # single-turn mode folds the actual position into one turn on enable
                    # (seen on an XC430: with Homing Offset -512, 3700 reads -396 after a
                    # torque off/on, and a goal of 3700 then turns a full revolution)
                    self._pos %= 4096.0
                self.set(Reg.GOAL_POSITION, round(self._pos + self.get(Reg.HOMING_OFFSET)))
            elif not self.torque_on:
                self._stop()
        if "Bus Watchdog" in names:
            self._last_rx = self._t
        if not names.isdisjoint(GOAL_ITEMS) and not self.torque_on and (
            self.drive_mode & DriveMode.TORQUE_ON_BY_GOAL_UPDATE
        ) and not self._hw_error & self.get(Reg.SHUTDOWN):
            self.set(Reg.TORQUE_ENABLE, 1)
        if "Goal Position" in names and self.torque_on and self.mode in POSITION_MODES:
            self._plan(self.get(Reg.GOAL_POSITION))
        if self.torque_on and self.mode == OperatingMode.VELOCITY and (
            "Goal Velocity" in names or not was_torque
        ):
            self._target_velocity = motion.velocity_unit_to_ticks(self.get(Reg.GOAL_VELOCITY))

    def _plan(self, goal: int) -> None:
        mem = self.mem
        homing = unpack_i(mem, self._a_homing)[0]
        p0 = self._pos + homing
        pv, pa = unpack_i(mem, self._a_profile_v)[0], unpack_i(mem, self._a_profile_a)[0]
        vlim = unpack_i(mem, self._a_vlimit)[0]
        if mem[self._a_drive] & TIME_BASED:
            self._traj = motion.plan_time_based(p0, self._vel, goal, pv, pa, vlim, self._t)
        else:
            self._traj = motion.plan_velocity_based(p0, self._vel, goal, pv, pa, vlim, self._t)
        if not self._traj.segments or (
            self._traj.kind == motion.ProfileKind.RECTANGULAR and abs(goal - p0) < 0.5
        ):
            # already there (the encoder reads the goal): with an unlimited acceleration the
            # velocity drops to 0 at once, so the servo is stopped, not moving a sub-tick
            self._traj = None
            self._pos = goal - homing
            self._vel = 0.0

    def reg_write(self, address: int, data: bytes) -> ErrorCode:
        """Reg Write: check ``data`` at ``address`` as a Write would, and keep it for
        :meth:`action` (Registered Instruction reads 1). Returns the status error code."""
        err = self.check_write(address, data)
        if err == ErrorCode.NONE:
            self.registered = (address, bytes(data))
            self.set(Reg.REGISTERED_INSTRUCTION, 1)
        return err

    def action(self) -> ErrorCode:
        """Action: apply the registered write, if any (INSTRUCTION error if none), and
        clear it. Returns the status error code."""
        if self.registered is None:
            return ErrorCode.INSTRUCTION
        address, data = self.registered
        self.registered = None
        self.set(Reg.REGISTERED_INSTRUCTION, 0)
        return self.write(address, data)


def _ramp(p: float, v: float, target: float, amax: float, dt: float) -> tuple[float, float]:
    """Velocity mode: approach ``target`` [ticks/s] at ``amax``, integrating position."""
    if math.isinf(amax) or v == target:
        return p + target * dt, target
    t_reach = abs(target - v) / amax
    a = math.copysign(amax, target - v)
    if dt <= t_reach:
        return p + v * dt + 0.5 * a * dt * dt, v + a * dt
    p += v * t_reach + 0.5 * a * t_reach * t_reach
    return p + target * (dt - t_reach), target

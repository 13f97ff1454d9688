"""Hardware files (``armik/data/hardware/*.toml``): parse, validate, cross-check with the model.

:func:`load_hardware` reads the file and checks everything the file alone can tell (types,
ranges, duplicate IDs, servo models known to the SDK). :func:`check_against_model` checks it
against the kinematic model it drives: unknown joints (did you mean), joint kinds, limits that
must lie inside the model's, and limits that must map into the servo's position range. Every
problem is a one-line :class:`~armik.errors.ConfigError` naming the file and the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from armik.core.spec import JointKind, JointSpec
from armik.errors import ConfigError, UnknownNameError
from armik.hardware.convert import ticks_per_rad
from armik.hardware.registers import Catalog
from armik.model.fields import ANGLE_DEG, LENGTH, RATIO, SPEED_DEG, SPEED_M, Fields
from armik.model.files import parse_toml, read_text

#: Baud rates the X series knows, by Baud Rate register index (e-Manual). 4.5M is left out:
#: the Python SDK refuses it.
BAUD_INDEX: Mapping[int, int] = {
    9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4, 3_000_000: 5, 4_000_000: 6,
}

_BUS_KEYS = (
    "port", "baud", "protocol", "return_delay_us", "stream_hz", "model", "watchdog_ms",
    "fast_sync_read",
)
_SERVO_KEYS = (
    "joint", "id", "model", "zero_tick", "direction", "gear_ratio", "min_deg", "max_deg",
    "max_velocity_deg_s", "profile_velocity", "profile_acceleration",
    "m_per_rad", "min_m", "max_m", "max_velocity_m_s",
)
_REVOLUTE_ONLY = ("min_deg", "max_deg", "max_velocity_deg_s")
_PRISMATIC_ONLY = ("min_m", "max_m", "max_velocity_m_s")


@dataclass(frozen=True)
class BusConfig:
    """``[bus]``: ``port`` ("" = simulated bus), ``baud`` [bit/s], ``return_delay_us`` [us],
    ``stream_hz`` [Hz], ``model`` (kinematic model name or path), ``watchdog_ms`` [ms],
    ``fast_sync_read``: read the servos with one Fast Sync Read per cycle (one reply packet;
    X-series firmware that supports it, unverified which versions; a failure falls back to a
    plain sync read that names the servo)."""

    port: str = ""
    baud: int = 1_000_000
    protocol: float = 2.0
    return_delay_us: int = 0
    stream_hz: float = 100.0
    model: str = ""
    watchdog_ms: int = 100
    fast_sync_read: bool = False  # Fast Sync Read (0x8A) in the stream; needs recent firmware

    @property
    def return_delay_units(self) -> int:
        """Return Delay Time register value (2 us per unit)."""
        return self.return_delay_us // 2

    @property
    def watchdog_units(self) -> int:
        """Bus Watchdog register value (20 ms per unit, 0 = off)."""
        return self.watchdog_ms // 20


@dataclass(frozen=True)
class ServoConfig:
    """One ``[[servo]]`` entry. Angles [deg] as in the file; ``lower``/``upper`` [rad].

    A servo driving a prismatic joint (a gripper) sets ``m_per_rad`` (joint travel [m] per
    radian of servo turn) and gives ``min_m``/``max_m`` [m], ``max_velocity_m_s`` [m/s]
    instead of the ``*_deg`` fields; ``lower``/``upper``/``max_velocity`` are then in metres.
    """

    joint: str
    id: int
    model: str
    zero_tick: int = 2048
    direction: int = 1
    gear_ratio: float = 1.0
    min_deg: float = -180.0
    max_deg: float = 180.0
    max_velocity_deg_s: float = 90.0
    profile_velocity: int = 0
    profile_acceleration: int = 0
    m_per_rad: float | None = None
    min_m: float = 0.0
    max_m: float = 0.0
    max_velocity_m_s: float = 0.0

    @property
    def prismatic(self) -> bool:
        """True when the servo drives a prismatic joint (``m_per_rad`` is set): its limits and
        speed are then in [m] and [m/s]."""
        return self.m_per_rad is not None

    @property
    def lower(self) -> float:
        """Lower limit [rad] ([m] for a prismatic joint)."""
        return self.min_m if self.prismatic else math.radians(self.min_deg)

    @property
    def upper(self) -> float:
        """Upper limit [rad] ([m] for a prismatic joint)."""
        return self.max_m if self.prismatic else math.radians(self.max_deg)

    @property
    def max_velocity(self) -> float:
        """Speed bound [rad/s] ([m/s] for a prismatic joint)."""
        return self.max_velocity_m_s if self.prismatic else math.radians(self.max_velocity_deg_s)

    def limits_text(self) -> str:
        """The limits as written in the file, e.g. ``[-90, 90] deg``."""
        if self.prismatic:
            return f"[{self.min_m:g}, {self.max_m:g}] m"
        return f"[{self.min_deg:g}, {self.max_deg:g}] deg"

    def ticks_per_unit(self, ticks_per_rev: int) -> float:
        """Servo ticks per joint unit: [tick/rad], or [tick/m] for a prismatic joint."""
        k = ticks_per_rad(ticks_per_rev, self.gear_ratio)
        return k / self.m_per_rad if self.m_per_rad is not None else k


@dataclass(frozen=True)
class HardwareConfig:
    """A whole hardware file. ``path`` is where it came from (None when built in memory)."""

    bus: BusConfig
    servos: tuple[ServoConfig, ...]
    path: Path | None = None

    @property
    def ids(self) -> tuple[int, ...]:
        """The servo IDs in file order (the order of every per-servo array of the arm)."""
        return tuple(s.id for s in self.servos)

    def servo_for(self, joint: str) -> ServoConfig:
        """The servo driving ``joint``; UnknownNameError (with "did you mean") if none does."""
        for s in self.servos:
            if s.joint == joint:
                return s
        raise UnknownNameError("joint", joint, [s.joint for s in self.servos], path=self.path)

    def with_zero_ticks(self, zero_ticks: Mapping[int, int]) -> HardwareConfig:
        """A copy with calibrated zero ticks (by servo ID) replacing the file's."""
        servos = tuple(
            replace(s, zero_tick=int(zero_ticks[s.id])) if s.id in zero_ticks else s
            for s in self.servos
        )
        return replace(self, servos=servos)


# --------------------------------------------------------------------------- parsing

#: Integer fields are read within the range of the register they end up in (or wider, where a
#: more specific check with its own message follows).
_I32 = 2**31 - 1


def _parse_bus(f: Fields) -> BusConfig:
    f.check_keys(_BUS_KEYS)
    path = f.path
    d = BusConfig()
    bus = BusConfig(
        port=f.string("port", d.port),
        baud=f.integer("baud", d.baud, lo=0, hi=_I32),
        protocol=f.number("protocol", d.protocol),
        return_delay_us=f.integer("return_delay_us", d.return_delay_us, lo=-_I32, hi=_I32),
        stream_hz=f.number("stream_hz", d.stream_hz),
        model=f.string("model", d.model),
        watchdog_ms=f.integer("watchdog_ms", d.watchdog_ms, lo=-_I32, hi=_I32),
        fast_sync_read=f.boolean("fast_sync_read", d.fast_sync_read),
    )
    if bus.baud not in BAUD_INDEX:
        raise ConfigError(
            f"baud {bus.baud} is not a Dynamixel baud rate",
            path=path, field="bus.baud",
            hint=f"use one of {', '.join(str(b) for b in BAUD_INDEX)}",
        )
    if bus.protocol != 2.0:
        raise ConfigError(
            f"protocol {bus.protocol:g} is not supported", path=path, field="bus.protocol",
            hint="armik speaks Protocol 2.0 (the SDK's sync read does not support 1.0)",
        )
    if not (0 <= bus.return_delay_us <= 508 and bus.return_delay_us % 2 == 0):
        raise ConfigError(
            f"return_delay_us = {bus.return_delay_us} must be even and within 0..508",
            path=path, field="bus.return_delay_us", hint="use 0 for the fastest bus",
        )
    if not 1.0 <= bus.stream_hz <= 1000.0:
        raise ConfigError(
            f"stream_hz = {bus.stream_hz:g} is outside 1..1000", path=path, field="bus.stream_hz"
        )
    if not (0 <= bus.watchdog_ms <= 2540 and bus.watchdog_ms % 20 == 0):
        raise ConfigError(
            f"watchdog_ms = {bus.watchdog_ms} must be a multiple of 20 within 0..2540",
            path=path, field="bus.watchdog_ms", hint="100 is a good value; 0 switches it off",
        )
    if 0 < bus.watchdog_ms <= 1000.0 / bus.stream_hz:
        raise ConfigError(
            f"watchdog_ms = {bus.watchdog_ms} is not longer than one stream cycle "
            f"({1000.0 / bus.stream_hz:.1f} ms)",
            path=path, field="bus.watchdog_ms", hint="make it at least 3 cycles",
        )
    return bus


def _parse_servo(f: Fields, catalog: Catalog) -> ServoConfig:
    where, path, raw = f.where, f.path, f.table
    f.check_keys(_SERVO_KEYS)
    d = ServoConfig(joint="", id=0, model="")
    s = ServoConfig(
        joint=f.name("joint"),
        id=f.integer("id", lo=-_I32, hi=_I32),
        model=f.name("model"),
        zero_tick=f.integer("zero_tick", d.zero_tick, lo=-_I32, hi=_I32),
        direction=f.integer("direction", d.direction, lo=-_I32, hi=_I32),
        gear_ratio=f.number("gear_ratio", d.gear_ratio, bound=RATIO),
        min_deg=f.number("min_deg", d.min_deg, bound=ANGLE_DEG),
        max_deg=f.number("max_deg", d.max_deg, bound=ANGLE_DEG),
        max_velocity_deg_s=f.number("max_velocity_deg_s", d.max_velocity_deg_s,
                                    bound=SPEED_DEG),
        profile_velocity=f.integer("profile_velocity", d.profile_velocity, lo=-_I32, hi=_I32),
        profile_acceleration=f.integer("profile_acceleration", d.profile_acceleration,
                                       lo=-_I32, hi=_I32),
    )
    if "m_per_rad" in raw:
        for key in _REVOLUTE_ONLY:
            if key in raw:
                raise ConfigError(
                    f"{key} does not apply to a prismatic servo (m_per_rad is set)", path=path,
                    field=f"{where}.{key}", hint="give min_m, max_m and max_velocity_m_s",
                )
        s = replace(
            s,
            m_per_rad=f.number("m_per_rad", bound=RATIO),
            min_m=f.number("min_m", bound=LENGTH),
            max_m=f.number("max_m", bound=LENGTH),
            max_velocity_m_s=f.number("max_velocity_m_s", bound=SPEED_M),
        )
        if not s.m_per_rad > 0.0:  # type: ignore[operator]
            raise ConfigError("m_per_rad must be positive", path=path, field=f"{where}.m_per_rad")
    else:
        for key in _PRISMATIC_ONLY:
            if key in raw:
                raise ConfigError(
                    f"{key} needs m_per_rad (metres of joint travel per servo radian)", path=path,
                    field=f"{where}.{key}",
                )
    if not 0 <= s.id <= 252:
        raise ConfigError(f"id {s.id} is outside 0..252", path=path, field=f"{where}.id")
    table = catalog.get(s.model, path=path, field=f"{where}.model")
    s = replace(s, model=table.name)  # canonical spelling
    if s.direction not in (1, -1):
        raise ConfigError(
            f"direction must be 1 or -1, got {s.direction}", path=path, field=f"{where}.direction"
        )
    if not s.gear_ratio > 0.0:
        raise ConfigError(
            f"gear_ratio must be positive, got {s.gear_ratio:g}", path=path,
            field=f"{where}.gear_ratio",
        )
    lo_key, hi_key, v_key = ("min_m", "max_m", "max_velocity_m_s") if s.prismatic else (
        "min_deg", "max_deg", "max_velocity_deg_s")
    if not getattr(s, lo_key) < getattr(s, hi_key):
        raise ConfigError(
            f"{lo_key} {getattr(s, lo_key):g} must be below {hi_key} {getattr(s, hi_key):g}",
            path=path, field=f"{where}.{lo_key}",
        )
    if not getattr(s, v_key) > 0.0:
        raise ConfigError(
            f"{v_key} must be positive, got {getattr(s, v_key):g}", path=path,
            field=f"{where}.{v_key}",
        )
    check_tick_range(s, catalog, path, f"{where}.zero_tick")
    for key in ("profile_velocity", "profile_acceleration"):
        if not 0 <= getattr(s, key) <= 32767:
            raise ConfigError(f"{key} must be within 0..32767", path=path, field=f"{where}.{key}")
    return s


def check_tick_range(s: ServoConfig, catalog: Catalog, path: str | Path | None,
                     field: str) -> None:
    """Refuse a servo whose limits, through its zero tick, leave the position range."""
    table = catalog.get(s.model)
    lo, hi = _tick_range(s, catalog)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < table.min_tick or hi > table.max_tick:
        lo_key, hi_key = ("min_m", "max_m") if s.prismatic else ("min_deg", "max_deg")
        raise ConfigError(
            f"joint '{s.joint}' (id {s.id}): limits {s.limits_text()} map to "
            f"ticks {lo:.0f}..{hi:.0f}, outside the {table.name}'s {table.min_tick}.."
            f"{table.max_tick} in position mode",
            path=path, field=field,
            hint=f"move zero_tick (recalibrate) or narrow {lo_key}/{hi_key}",
        )


def _tick_range(s: ServoConfig, catalog: Catalog) -> tuple[float, float]:
    k = s.ticks_per_unit(catalog.get(s.model).ticks_per_rev)
    a = s.zero_tick + s.direction * k * s.lower
    b = s.zero_tick + s.direction * k * s.upper
    return min(a, b), max(a, b)


def parse_hardware(data: Mapping[str, Any], path: Path, catalog: Catalog) -> HardwareConfig:
    """Validate an already-parsed TOML document (see module docstring)."""
    top = Fields(data, path, "")
    top.check_keys(("bus", "servo", "teleop"))  # [teleop]: armik.hardware.teleop reads it
    bus = _parse_bus(top.table_of("bus"))
    entries = top.each("servo")
    if not entries:
        raise ConfigError(
            "no servos", path=path, field="servo", hint="add one [[servo]] table per joint"
        )
    servos: list[ServoConfig] = []
    for i, f in enumerate(entries):
        s = _parse_servo(f, catalog)
        for j, other in enumerate(servos):
            if other.id == s.id:
                raise ConfigError(
                    f"duplicate servo id {s.id} (also servo[{j}], joint '{other.joint}')",
                    path=path, field=f"servo[{i}].id", hint="every servo needs its own ID",
                )
            if other.joint == s.joint:
                raise ConfigError(
                    f"joint '{s.joint}' is driven twice (also servo[{j}], id {other.id})",
                    path=path, field=f"servo[{i}].joint",
                )
        servos.append(s)
    return HardwareConfig(bus=bus, servos=tuple(servos), path=path)


def load_hardware(path: str | Path, catalog: Catalog) -> HardwareConfig:
    """Read and validate a hardware file (no model check: see :func:`check_against_model`)."""
    p = Path(path)
    text = read_text(p, kind="hardware", missing="hardware file not found",
                     hint="see armik/data/hardware/ for examples")
    return parse_hardware(parse_toml(text, p), p, catalog)


def q_index(config: HardwareConfig, model: Any) -> list[int]:
    """Each servo's entry in ``model``'s q, in file order (the joints must exist: see
    :func:`check_against_model`)."""
    return [model.joint_slice(s.joint).start for s in config.servos]


def check_against_model(config: HardwareConfig, joints: Sequence[JointSpec]) -> None:
    """Cross-check with the model's joints: names, kinds and limits (tolerance 1e-6 deg)."""
    by_name = {j.name: j for j in joints}
    movable = [j.name for j in joints if j.kind is not JointKind.FIXED]
    for i, s in enumerate(config.servos):
        field = f"servo[{i}].joint"
        joint = by_name.get(s.joint)
        if joint is None:
            raise UnknownNameError("joint", s.joint, movable, path=config.path, field=field)
        if joint.kind is JointKind.PRISMATIC and not s.prismatic:
            raise ConfigError(
                f"joint '{s.joint}' is prismatic: give m_per_rad, min_m, max_m and "
                "max_velocity_m_s instead of the *_deg fields", path=config.path, field=field,
            )
        if joint.kind is JointKind.REVOLUTE and s.prismatic:
            raise ConfigError(
                f"joint '{s.joint}' is revolute: m_per_rad/min_m/max_m apply only to a "
                "prismatic joint", path=config.path, field=field,
            )
        if joint.kind not in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            raise ConfigError(
                f"joint '{s.joint}' is {joint.kind.value}; a servo can drive only a revolute "
                "or prismatic joint", path=config.path, field=field,
            )
        if joint.lower and joint.upper:
            lo, hi = joint.lower[0], joint.upper[0]
            unit, f = ("m", 1.0) if s.prismatic else ("deg", 180.0 / math.pi)
            if s.lower < lo - 1e-9 or s.upper > hi + 1e-9:
                key = "min_m" if s.prismatic else "min_deg"
                raise ConfigError(
                    f"joint '{s.joint}' (id {s.id}): limits {s.limits_text()} are outside the "
                    f"model's [{lo * f:.6g}, {hi * f:.6g}] {unit}",
                    path=config.path, field=f"servo[{i}].{key}",
                    hint="narrow the limits to lie inside the model's joint limits",
                )

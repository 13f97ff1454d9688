"""An :class:`armik.control.io.ArmLink` over a :class:`Stream`: what ``armik mirror`` hands the
viewer. Converts between the model's q layout (``dof`` entries) and the servos (file order).

It keeps no torque state of its own: following, torque on and connected are all derived from
the stream (:attr:`Stream.torque`, :attr:`Stream.state`), and its notices go through
:meth:`Stream.notice` (the stream's lock), never by writing the stream's fields."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armik.control.io import LinkStatus, ServoStatus
from armik.hardware.stream import Stream, StreamState, Torque


class HardwareLink:
    """``q_index[k]`` is where servo ``k``'s joint lives in the model's q (length ``dof``)."""

    def __init__(self, stream: Stream, q_index: Sequence[int], dof: int) -> None:
        if len(q_index) != len(stream.arm.ids):
            raise ValueError("one q index per servo")
        if any(not 0 <= i < dof for i in q_index):
            raise ValueError(f"q indices {list(q_index)} outside 0..{dof - 1}")
        self.stream = stream
        self.q_index = np.asarray(q_index, dtype=np.int64)
        self.dof = dof
        self._last_q: np.ndarray | None = None

    def send(self, q: np.ndarray) -> None:
        """Take the model's pose ``q`` (``dof`` entries [rad], [m] for prismatic joints) as the
        servos' next goal, unless following; a pose of another length (the viewer switched
        models) is ignored with a notice. Returns at once: the stream does the I/O."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (self.dof,):  # another model's pose (the viewer switched models): ignore
            self.stream.notice(f"ignored a pose with {q.shape[0]} values; the servos drive a "
                               f"model with {self.dof}")
            return
        self._last_q = q.copy()
        if self.stream.torque is not Torque.FOLLOW:
            self.stream.command(q[self.q_index])

    def read(self) -> np.ndarray | None:
        """The model's pose with the servos' joints at their latest present positions and the
        other entries at the last pose sent (zeros before one); None before the first read."""
        stamped = self.read_stamped()
        return None if stamped is None else stamped[1]

    def read_stamped(self) -> tuple[float, np.ndarray] | None:
        """``(t, q)``: :meth:`read`'s pose and when the stream read the servos (its clock, [s]);
        what a recording stamps a pose with (see :meth:`Stream.present_stamped`)."""
        stamped = self.stream.present_stamped()
        if stamped is None:
            return None
        base = self._last_q.copy() if self._last_q is not None else np.zeros(self.dof)
        base[self.q_index] = stamped[1]
        return stamped[0], base

    def set_torque(self, on: bool) -> None:
        """Torque on (refused while a servo is missing: :func:`torque_refusal` says why) or
        off."""
        if on and self.stream.state not in (StreamState.RUNNING, StreamState.LIMP):
            return
        self.stream.request_torque(on)

    def emergency_stop(self) -> None:
        """Torque off now (see :meth:`Stream.emergency_stop`); any thread."""
        self.stream.emergency_stop()

    def set_follow(self, on: bool) -> None:
        """Follow mode on (torque off, :meth:`read` shows the arm moved by hand) or off (torque
        stays off, and the goal becomes where the hand left the arm)."""
        self.stream.follow(on)
        if not on:
            present = self.stream.present()
            if present is not None:  # the goal starts where the hand left the arm
                self.stream.command(present)

    def status(self) -> LinkStatus:
        """The stream's state now for the viewer's status line: connection, torque, follow,
        missing servos, rate [Hz], latency [ms], each servo's temperature [degC] and voltage
        [V], the last message, and cycle figures in ``extra``."""
        s = self.stream
        stats = s.stats()
        health, errors = s.health()
        servos = []
        for srv in s.arm.servos:
            h = health.get(srv.id)
            servos.append(ServoStatus(
                joint=srv.joint, servo_id=srv.id,
                temperature_c=None if h is None or math.isnan(h.temperature_c) else
                h.temperature_c,
                voltage_v=None if h is None or math.isnan(h.voltage_v) else h.voltage_v,
                error=errors.get(srv.id, ""),
            ))
        loads = {f"load_{sid}": float(h.load) for sid, h in health.items()}
        state = s.state
        names = s.arm.bus.ctx.names
        return LinkStatus(
            connected=state in (StreamState.RUNNING, StreamState.LIMP),
            torque_on=state is StreamState.RUNNING,
            following=s.torque is Torque.FOLLOW,
            reconnecting=state is StreamState.RECONNECTING,
            starting=state is StreamState.IDLE,
            missing=tuple(f"servo {sid} ({names.get(sid, '?')})" for sid in s.missing),
            rate_hz=stats.rate_hz,
            latency_ms=stats.latency_ms,
            servos=tuple(servos),
            message=s.message,
            extra={"cpu_ms": stats.cpu_ms, "cycle_ms": stats.cycle_ms,
                   "timeouts": float(stats.timeouts), "corrupt": float(stats.corrupt), **loads},
        )

"""The fixed-rate streaming loop: latest goal out (sync write), present pose in (sync read).

One background thread per arm owns the bus while it runs; other threads only set the latest
command or the user's torque wish (:class:`Torque`: on, off, follow), which the loop makes true
at the start of its next cycle. The loop runs at the hardware file's ``stream_hz`` independent
of any viewer, never catches up in bursts after a late cycle, and measures its rate, CPU time
per cycle and the latency from a new command to the sync write that carries it. One cycle is
:class:`~armik.hardware.pipeline.Pipeline` (build / send / collect).

One torque state: :attr:`Arm.torque_on` is what the servos were last told; the user's wish is
:attr:`Stream.torque`; :attr:`Stream.state` (RUNNING / LIMP) and the link's status are derived
from the two.

Faults: a servo that misses ``lost_after`` consecutive cycles (each cycle retries a failed read
once at once), any hardware alert or error byte, and a port that disappears stop the stream;
the servos still reachable get torque off, and the one-line reason is kept in
:attr:`Stream.message`. With ``reconnect=True`` a servo that stops answering is not the end:
the others are made safe, the stream waits (pinging with backoff, state RECONNECTING) until
every servo answers, configures the one that came back (a power cycle reset its RAM) and starts
again from where each servo stands, with a soft start if torque was on and the user did not
switch it off (E) meanwhile. A single timeout or corrupt packet is counted and retried on the
next cycle. Positions of a servo that did not answer are never replaced by zeros: the last good
value stays, flagged stale.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from armik.errors import ArmikError, CorruptPacket, PortError, ServoTimeout
from armik.hardware.arm import START_TOLERANCE, Arm, Health
from armik.hardware.pipeline import HEALTH_EVERY, Cycle, Layout, Pipeline, Target
from armik.hardware.recovery import Reconnect
from armik.hardware.registers import Register
from armik.hardware.syncio import SyncRead

__all__ = ["HEALTH_EVERY", "SOFT_START_DEG_S", "Stream", "StreamState", "StreamStats", "Torque"]

log = logging.getLogger(__name__)

#: Soft start speed [deg/s]: from the present pose to the first goal, bounded and slow.
SOFT_START_DEG_S = 30.0


class StreamState(Enum):
    """What the stream is doing. RUNNING and LIMP are derived from the one torque record,
    :attr:`Arm.torque_on` (what was last written to the servos)."""

    IDLE = "idle"
    RUNNING = "running"  # torque on, goals streamed
    LIMP = "limp"  # torque off, reading only (follow mode, after T or E)
    RECONNECTING = "reconnecting"  # a servo stopped answering; the others are safe; waiting
    STOPPED = "stopped"  # a fault ended the stream; see message
    CLOSED = "closed"


class Torque(Enum):
    """What the user asked for (T, E, G): the stream makes the servos match it. FOLLOW is
    torque off with the model following the arm moved by hand."""

    ON = "on"
    OFF = "off"
    FOLLOW = "follow"


class _Phase(Enum):
    IDLE = "idle"
    STREAMING = "streaming"
    RECONNECTING = "reconnecting"
    STOPPED = "stopped"
    CLOSED = "closed"


class _Req(Enum):
    TORQUE_ON = "torque on"
    TORQUE_OFF = "torque off"


@dataclass(frozen=True)
class StreamStats:
    """Measured figures: ``rate_hz`` [Hz], ``latency_ms`` median command -> goal written [ms],
    ``cpu_ms`` median host CPU per cycle [ms], ``cycle_ms`` median wall time of the I/O [ms],
    ``pipelined``: cycles whose write left before the previous replies were absorbed."""

    rate_hz: float
    latency_ms: float
    latency_p95_ms: float
    cpu_ms: float
    cycle_ms: float
    cycles: int
    timeouts: int
    corrupt: int
    pipelined: int = 0
    reconnects: int = 0


def _median(values: deque[float]) -> float:
    return float(np.median(np.fromiter(values, float))) if values else float("nan")


def _p95(values: deque[float]) -> float:
    return float(np.percentile(np.fromiter(values, float), 95)) if values else float("nan")


class Stream:
    """Stream ``arm`` (already connected). ``start()`` spawns the thread; ``stop()`` joins it.

    ``torque`` says whether torque goes on when the stream starts. ``reconnect``: a servo that
    stops answering is waited for and re-armed (see the module docstring) instead of ending
    the stream. ``clock`` is the wall clock [s] (injectable for tests); the loop sleeps with
    ``sleep``. ``trace``, if given, is called in the loop thread with every cycle's I/O and CPU
    time [s] (benchmarks keep them all; ``stats()`` summarises the last 500).
    """

    def __init__(
        self,
        arm: Arm,
        *,
        torque: bool = True,
        lost_after: int = 3,
        fast_read: bool | None = None,
        soft_start_deg_s: float = SOFT_START_DEG_S,
        reconnect: bool = False,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
        trace: Callable[[float, float], None] | None = None,
    ) -> None:
        self.arm = arm
        self.trace = trace
        self.period = arm.period_s
        self.lost_after = lost_after
        self.fast_read = arm.config.bus.fast_sync_read if fast_read is None else fast_read
        self.reconnect = reconnect
        self.clock = clock
        self.sleep = sleep
        soft = arm.tick_map.tick_velocity(np.full(len(arm.ids), np.radians(soft_start_deg_s)))
        self._soft_step = np.maximum(np.floor(soft * self.period), 1).astype(np.int64)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._reconnect = Reconnect(arm, self._stop)
        self._thread: threading.Thread | None = None
        self._requests: deque[_Req] = deque()
        # shared state (under _lock)
        self._torque = Torque.ON if torque else Torque.OFF  # the user's wish
        self._phase = _Phase.IDLE
        self._message = ""
        self._missing: tuple[int, ...] = ()  # servos not answering while RECONNECTING
        self._target: np.ndarray | None = None  # [rad], servo order
        self._target_seq = 0
        self._target_t = 0.0
        self._present: np.ndarray | None = None  # [tick]
        self._present_t = math.nan  # self.clock() when _present was read [s]
        self._velocity = np.zeros(len(arm.ids))  # [joint unit/s]
        # Present Velocity raw unit -> joint unit/s: servo rad/s -> tick/s -> joint unit/s
        self._vel_scale = np.array([
            arm.tables[i].velocity_unit * arm.tables[i].ticks_per_rev / (2.0 * np.pi)
            for i in arm.ids]) * arm.tick_map.direction / arm.tick_map.scale
        self._stale = np.zeros(len(arm.ids), dtype=bool)
        self._health: dict[int, Health] = {}
        self._errors: dict[int, str] = {}
        self.last_sent: np.ndarray | None = None  # [tick]
        # measurements (loop thread only, read as snapshots)
        self._starts: deque[float] = deque(maxlen=200)
        self._lat: deque[float] = deque(maxlen=500)
        self._cpu: deque[float] = deque(maxlen=500)
        self._io: deque[float] = deque(maxlen=500)
        self._cycles = 0
        self._timeouts = 0
        self._corrupt = 0
        self._misses = np.zeros(len(arm.ids), dtype=np.int64)
        self.watchdog_trips = 0
        self.reconnects = 0
        self.dropped = 0  # commands refused because they were not finite
        self._epoch = 0  # bumped by an emergency stop: packets built before it are not sent
        self._sent_seq = 0
        self._pipe: Pipeline | None = None

    # ------------------------------------------------------------------ public, any thread

    @property
    def state(self) -> StreamState:
        """Derived: the stream's phase, and while streaming whether torque is on."""
        with self._lock:
            phase = self._phase
        if phase is _Phase.STREAMING:
            return StreamState.RUNNING if self.arm.torque_on else StreamState.LIMP
        return StreamState(phase.value)

    @property
    def torque(self) -> Torque:
        """What the user asked for (T, E, G); the loop makes the servos match it."""
        with self._lock:
            return self._torque

    @property
    def missing(self) -> tuple[int, ...]:
        """IDs of the servos the stream is waiting for (RECONNECTING), else ()."""
        with self._lock:
            return self._missing

    @property
    def message(self) -> str:
        """The last one-line fault or notice ("" if none)."""
        with self._lock:
            return self._message

    def notice(self, text: str) -> None:
        """Post a one-line notice (any thread); the link's status shows the latest."""
        with self._lock:
            self._message = text

    def command(self, q_servo: np.ndarray) -> None:
        """Set the latest goal [rad] ([m] for a prismatic joint), one entry per servo in file
        order; the loop sends it, through the safety gate, at its next cycle. ValueError if the
        length is wrong; a goal with a NaN or infinity is dropped (counted in ``dropped``) and
        the previous one stays."""
        q = np.asarray(q_servo, dtype=np.float64).reshape(-1)
        if q.shape != (len(self.arm.ids),):
            raise ValueError(f"expected {len(self.arm.ids)} joint values, got {q.shape}")
        with self._lock:
            if not np.all(np.isfinite(q)):
                self.dropped += 1  # a NaN never reaches a servo; keep the previous goal
                return
            self._target = q.copy()
            self._target_seq += 1
            self._target_t = self.clock()

    def sent_goal(self, q_servo: np.ndarray) -> bool:
        """Whether the last goal written is ``q_servo`` [rad] (servo order) as the safety gate
        clamps it: the stream has caught up with that command."""
        goal = self.arm.gate.clamp(self.arm.tick_map.to_ticks(np.asarray(q_servo, float)))
        last = self.last_sent
        return last is not None and bool(np.array_equal(last, goal))

    def present(self) -> np.ndarray | None:
        """Latest present pose [rad] in file order, or None before the first read."""
        stamped = self.present_stamped()
        return None if stamped is None else stamped[1]

    def present_stamped(self) -> tuple[float, np.ndarray] | None:
        """``(t, q)``: the latest present pose [rad] in file order and the time it was read
        (``self.clock()``, [s]), or None before the first read. A recording stamps each pose
        with ``t``, not with when it asked: on a busy host the stream's thread can be a few
        cycles late, and a pose stamped late gives a step to the next one that no servo made
        (a speed above the joint's limit in the recorded clip)."""
        with self._lock:
            if self._present is None:
                return None
            return self._present_t, self.arm.tick_map.to_q(self._present)

    def present_velocity(self) -> np.ndarray:
        """Latest Present Velocity of each joint [rad/s] ([m/s] for a prismatic one)."""
        with self._lock:
            return self._velocity.copy()

    def present_ticks(self) -> np.ndarray | None:
        """Latest Present Position of each servo [tick] in file order (a copy), or None before
        the first read; a servo that did not answer keeps its last good value."""
        with self._lock:
            return None if self._present is None else self._present.copy()

    def health(self) -> tuple[dict[int, Health], dict[int, str]]:
        """``(health, errors)`` by servo ID, copies: the latest load, voltage [V] and
        temperature [degC] (read every HEALTH_EVERY cycles), and why a servo's last read failed
        ("no reply", "corrupt"); errors is empty once a read brings every servo back."""
        with self._lock:
            return dict(self._health), dict(self._errors)

    def request_torque(self, on: bool) -> None:
        """Torque on (from where the servos stand, soft start) or off, at the next cycle."""
        with self._lock:
            self._torque = Torque.ON if on else Torque.OFF
            self._requests.append(_Req.TORQUE_ON if on else _Req.TORQUE_OFF)

    def follow(self, on: bool) -> None:
        """Follow mode: torque off, and the present pose is the one to show. Leaving it keeps
        torque off (T switches it on)."""
        with self._lock:
            self._torque = Torque.FOLLOW if on else Torque.OFF
            if on:
                self._requests.append(_Req.TORQUE_OFF)

    def emergency_stop(self) -> None:
        """Torque off now, from any thread. A read still in flight is collected first (the bus
        is half duplex), and the loop sends no goal it built before this call."""
        with self._lock:
            self._torque = Torque.OFF
            self._requests.clear()
            self._epoch += 1  # the loop sends no goal built before this
            missing = self._missing
        try:
            self.arm.disable(skip=missing)
        except ArmikError as err:
            self.notice(f"emergency stop: {err}")

    def stats(self) -> StreamStats:
        """The figures measured so far: rate over the last 200 cycle starts, medians (and the
        latency's 95th percentile) over the last 500 cycles, counts since the start; NaN where
        nothing was measured yet."""
        starts = list(self._starts)
        rate = (len(starts) - 1) / (starts[-1] - starts[0]) if len(starts) > 2 else 0.0
        pipe = self._pipe
        return StreamStats(
            rate_hz=rate, latency_ms=1e3 * _median(self._lat), latency_p95_ms=1e3 * _p95(self._lat),
            cpu_ms=1e3 * _median(self._cpu), cycle_ms=1e3 * _median(self._io),
            cycles=self._cycles, timeouts=self._timeouts, corrupt=self._corrupt,
            pipelined=0 if pipe is None else pipe.pipelined, reconnects=self.reconnects,
        )

    def start(self) -> Stream:
        """Start the loop thread (once; RuntimeError if already started) and return the
        stream."""
        if self._thread is not None:
            raise RuntimeError("stream already started")
        self._thread = threading.Thread(target=self._run, name="armik-stream", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Ask the loop to end and join its thread (waiting at most 5 s); the state becomes CLOSED
        unless a fault already STOPPED it. Does not switch torque off: the arm's ``with`` block
        does."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._lock:
            if self._phase is not _Phase.STOPPED:
                self._phase = _Phase.CLOSED

    def __enter__(self) -> Stream:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def alive(self) -> bool:
        """True while the loop thread runs (started, and neither stopped nor ended by a
        fault)."""
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------------------ the loop

    def _run(self) -> None:
        resumed: tuple[int, ...] = ()
        while True:
            try:
                self._loop(resumed)
                return  # stop() asked
            except ArmikError as err:
                lost = self._lost_servo(err)
                if lost is None:
                    self._fault(err)
                    return
                resumed = self._wait_for_servos(err, lost)
                if not resumed:
                    return  # stop() asked while waiting, or a fault ended it
            except Exception as err:  # a bug must not leave the servos streaming stale goals
                log.exception("stream loop crashed")
                self._fault(ArmikError(f"stream loop crashed: {err!r}"))
                return

    def _lost_servo(self, err: ArmikError) -> int | None:
        """The servo to wait for, when ``err`` is one that reconnecting can survive."""
        sid = getattr(err, "servo_id", None)
        if not self.reconnect or not isinstance(err, ServoTimeout | CorruptPacket):
            return None
        return sid if sid in self.arm.ids else None

    def _pipeline(self, prev: np.ndarray) -> Pipeline:
        return Pipeline(self.arm, Layout.of(self.arm), fast_read=self.fast_read,
                        soft_step=self._soft_step, target=self._snapshot,
                        send_guard=self._send_current, count=self._count, on_sent=self._sent,
                        prev=prev)

    def _loop(self, resumed: tuple[int, ...] = ()) -> None:
        arm = self.arm
        present = arm.read_positions()
        with self._lock:
            self._present = present.copy()
            self._present_t = self.clock()
        pipe = self._pipe = self._pipeline(present.copy())
        if resumed:
            self._resume_message(resumed, present)
        if self.torque is Torque.ON:
            pipe.restart(arm.enable(present))
        with self._lock:
            self._phase = _Phase.STREAMING
        next_t = self.clock()
        behind = False
        while not self._stop.is_set():
            t0 = self.clock()
            c0 = time.thread_time()
            self._starts.append(t0)
            self._serve_requests(pipe)
            if (arm.torque_on and arm.watchdog_armed
                    and self._cycles % HEALTH_EVERY == HEALTH_EVERY // 2):
                self._check_watchdog(pipe)
            full = self._cycles % HEALTH_EVERY == 0
            cycle = pipe.send(full)  # goals out and the read request, in one write
            if behind:  # no time to spare: build the next cycle while the replies are due
                pipe.build_ahead((self._cycles + 1) % HEALTH_EVERY == 0)
            result = pipe.collect(cycle)  # present in (and the next cycle out, if built)
            self._absorb(result, pipe.layout, full)
            self._cycles += 1
            io, cpu = self.clock() - t0, time.thread_time() - c0
            self._io.append(io)
            self._cpu.append(cpu)
            if self.trace is not None:
                self.trace(io, cpu)
            next_t += self.period
            delay = next_t - self.clock()
            behind = delay <= 0
            if behind:
                next_t = self.clock()  # late: no burst to catch up
            else:
                self.sleep(delay)

    def _serve_requests(self, pipe: Pipeline) -> None:
        """Torque on / off asked by other threads since the last cycle."""
        with self._lock:
            reqs = list(self._requests)
            self._requests.clear()
        arm = self.arm
        for req in reqs:
            pipe.ahead = None
            if req is _Req.TORQUE_ON and not arm.torque_on:
                pipe.restart(arm.enable(self.present_ticks()))
            elif req is _Req.TORQUE_OFF:
                arm.disable()

    def _check_watchdog(self, pipe: Pipeline) -> None:
        """A servo whose Bus Watchdog fired (host or USB stall) ignores goals: re-arm it. One
        whose watchdog reads 0 lost power for a moment (torque off, RAM reset) without missing
        enough reads to be lost: configure it again and switch torque on from where every
        servo stands (soft start)."""
        arm = self.arm
        tripped, reset = arm.watchdog_check()
        if reset:
            for sid in reset:
                arm.rejoin(sid)
            pipe.restart(arm.enable(arm.read_positions()))
            self.reconnects += 1
            names = ", ".join(arm.bus.ctx.servo(sid) for sid in reset)
            message = (f"{names} lost power for a moment (torque off, settings reset); "
                       "configured again, torque back on from where the servos stand "
                       "(soft start)")
            self.notice(message)
            log.warning("%s", message)
            return
        if not tripped:
            return
        now_ticks = self.present_ticks()
        prev = pipe.prev
        pipe.restart(arm.rearm_watchdog(tripped, prev, prev if now_ticks is None else now_ticks))
        self.watchdog_trips += 1
        message = (
            f"Bus Watchdog fired on servo(s) {', '.join(map(str, tripped))} (no packet "
            f"for {arm.config.bus.watchdog_ms} ms: a host or USB stall); re-armed, "
            "resuming with a soft start")
        self.notice(message)
        log.warning("%s", message)

    def _snapshot(self) -> Target:
        with self._lock:
            running = (self._phase is _Phase.STREAMING and self._torque is Torque.ON
                       and self.arm.torque_on)
            return Target(self._target, self._target_seq, self._target_t, running, self._epoch)

    def _send_current(self, cycle: Cycle) -> bool:
        """Send ``cycle`` unless an emergency stop came after it was built (then False: build
        again). The check and the write hold the state lock, so a stop cannot slip between."""
        with self._lock:
            if cycle.epoch != self._epoch:
                return False
            self.arm.bus.send(cycle.exchange)
            return True

    def _sent(self, cycle: Cycle) -> None:
        """Book a goal that went out: the latency of a new command, the last goal sent."""
        if cycle.seq != self._sent_seq:
            self._lat.append(self.clock() - cycle.t_cmd)
            self._sent_seq = cycle.seq
        self.last_sent = cycle.sent

    def _count(self, result: SyncRead) -> None:
        for err in result.failures.values():
            if isinstance(err, ServoTimeout):
                self._timeouts += 1
            elif isinstance(err, CorruptPacket):
                self._corrupt += 1
            else:
                continue
            self.notice(f"{err} (retrying)")

    def _absorb(self, result: SyncRead, layout: Layout, full: bool) -> None:
        arm = self.arm
        start = layout.spans[full][0]
        with self._lock:
            present = self._present.copy() if self._present is not None else None
            velocity = self._velocity.copy()
        for k, sid in enumerate(arm.ids):
            if sid in result.data and present is not None:
                present[k] = result.value(sid, start, layout.position)
                velocity[k] = result.value(sid, start, layout.velocity) * self._vel_scale[k]
                self._stale[k] = False
                self._misses[k] = 0
                if full and layout.health:
                    self._read_health(result, sid, start, layout)
        for sid, err in result.failures.items():
            k = arm.ids.index(sid)
            if isinstance(err, ServoTimeout | CorruptPacket):
                self._stale[k] = True
                self._misses[k] += 1
                with self._lock:
                    self._errors[sid] = "no reply" if isinstance(err, ServoTimeout) else "corrupt"
                if self._misses[k] >= self.lost_after:
                    raise type(err)(
                        f"{arm.bus.ctx.servo(sid)} stopped answering ({self._misses[k]} cycles in "
                        f"a row, each read retried once: {err})", servo_id=sid,
                    )
            else:
                raise err
        with self._lock:
            if not result.failures:
                self._errors.clear()
            self._present = present
            self._present_t = self.clock()
            self._velocity = velocity

    def _read_health(self, result: SyncRead, sid: int, start: int, layout: Layout) -> None:
        table = self.arm.tables[sid]
        load_reg = Register.PRESENT_CURRENT if table.has(Register.PRESENT_CURRENT) else (
            Register.PRESENT_LOAD)
        load = result.value(sid, start, table[load_reg]) if table.has(load_reg) and (
            table[load_reg].address >= start) else 0
        volt = layout.health.get(Register.PRESENT_INPUT_VOLTAGE)
        temp = layout.health.get(Register.PRESENT_TEMPERATURE)
        with self._lock:
            self._health[sid] = Health(
                load=load,
                voltage_v=0.1 * result.value(sid, start, volt) if volt else float("nan"),
                temperature_c=float(result.value(sid, start, temp)) if temp else float("nan"),
            )

    # ------------------------------------------------------------------ faults, reconnecting

    def _make_safe(self, skip: tuple[int, ...]) -> str:
        """Torque off on every servo but ``skip``; the tail of the fault's message."""
        try:
            self.arm.disable(skip=skip)
            return "torque is off on the other servos"
        except ArmikError as second:
            return f"making the others safe failed too: {second}"

    def _fault(self, err: ArmikError) -> None:
        """Stop streaming; make every reachable servo safe; keep the one-line reason."""
        if isinstance(err, PortError):
            message = f"{err}; the servos' Bus Watchdog stops them"
        else:
            sid = getattr(err, "servo_id", None)
            tail = self._make_safe(() if sid is None else (sid,))
            if tail.startswith("torque"):
                tail = "streaming stopped, " + tail
            else:
                tail = "streaming stopped; " + tail
            message = f"{err}; {tail}"
        with self._lock:  # the message and the phase together
            self._message = message
            self._phase = _Phase.STOPPED
        log.error("%s", message)

    def _wait_for_servos(self, err: ArmikError, lost: int) -> tuple[int, ...]:
        """A servo stopped answering: make the others safe, say so once, then ping every
        servo (backoff) until all answer and the lost ones are configured again. Returns the
        servos that came back, or () if the stream was stopped (or a fault ended it)."""
        tail = self._make_safe((lost,))
        with self._lock:
            self._phase = _Phase.RECONNECTING
            self._missing = (lost,)
            self._message = (f"{err}; {tail}; reconnecting: armik re-arms it when it answers "
                             "again (E keeps torque off)")
            self._errors[lost] = "no reply"
        log.warning("%s", self._message)
        self._starts.clear()  # no rate while nothing streams

        def on_round(missing: tuple[int, ...]) -> None:
            with self._lock:
                self._requests.clear()  # the wish (self._torque) is what counts on return
                self._missing = missing

        try:
            back = self._reconnect.wait((lost,), on_round)
        except ArmikError as other:
            self._fault(other)
            return ()
        if back:
            self.reconnects += 1
            self._misses[:] = 0
        return back

    def _resume_message(self, back: tuple[int, ...], present: np.ndarray) -> None:
        """Say what happens now that ``back`` answer again: re-armed, or torque stays off
        (E, T or G meanwhile, or a servo moved outside its limits while it was off)."""
        arm = self.arm
        names = ", ".join(arm.bus.ctx.servo(sid) for sid in back)
        outside = [arm.bus.ctx.servo(arm.ids[k])
                   for k in np.flatnonzero(~arm.gate.inside(present, START_TOLERANCE))]
        with self._lock:
            if outside and self._torque is Torque.ON:
                self._torque = Torque.OFF
                self._message = (f"{names} answers again, but {', '.join(outside)} rests outside "
                                 "its limits: torque stays off; move it inside by hand, then T")
            elif self._torque is Torque.ON:
                self._message = (f"{names} answers again: reconnected; torque back on from where "
                                 "the servos stand (soft start)")
            else:
                self._message = f"{names} answers again: reconnected; torque stays off (T: on)"
            self._missing = ()
        log.warning("%s", self._message)

"""``armik serve``'s engine: a running :class:`~armik.hardware.stream.Stream` exposed over Zenoh.

The server publishes the measured pose every stream period, takes goal poses and timed
trajectories from the one client holding the lease (:mod:`armik.net.lease`), and never trusts
the wire: every payload is decoded with size caps and finite checks (:mod:`armik.net.wire`,
:mod:`armik.net.ros`), and every goal goes through the stream, whose safety gate applies the
joint limits, the velocity caps and the soft start on this side. A holder silent for longer than
``deadline_s`` loses the lease and the arm holds where it stands; after ``watchdog_s`` more of
no commanding client, torque goes off unless ``hold``. Torque is off when serving starts; a
client turns it on (soft start from where the servos stand).

Threads: the state publisher (the stream period), the watchdog (20 Hz), a trajectory player
while one plays, and Zenoh's callback threads, which only decode, check and hand a goal to the
stream (which returns at once).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from armik.hardware.stream import Stream, StreamState, Torque
from armik.net import wire
from armik.net.lease import Lease
from armik.net.ros import WireError
from armik.net.wire import State

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServeOptions:
    """``name``: the arm's key prefix ``armik/<name>``; ``deadline_s`` [s]: holder silence
    before the arm holds; ``watchdog_s`` [s]: no commanding client for this long after that
    and torque goes off, unless ``hold``; ``read_only``: state only, no goals."""

    name: str
    model: str
    deadline_s: float = 0.5
    watchdog_s: float = 2.0
    hold: bool = False
    read_only: bool = False


class Server:
    """Serve ``stream`` (started, torque off); ``joints`` are the servos' joint names in file
    order. ``open(session)`` declares the Zenoh entities; ``close()`` undoes it (torque is the
    caller's: the Arm's ``with`` block). ``clock`` [s] is injectable."""

    def __init__(self, stream: Stream, joints: Sequence[str], options: ServeOptions, *,
                 clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time) -> None:
        self.stream = stream
        self.joints = tuple(joints)
        self.options = options
        self.clock = clock
        self.wall = wall
        self.prefix = f"armik/{options.name}"
        self.lease = Lease(options.deadline_s)
        self._lock = threading.Lock()  # lease, holding, trajectory, counters
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._entities: list[Any] = []
        self._session: Any = None
        self._state_pub: Any = None
        self._holding_since: float | None = None  # no commanding client since [s]
        self._torque_off_sent = False
        self._estopped = False  # an emergency stop: no implicit torque on until a torque request
        self._goal: np.ndarray | None = None  # the last goal handed to the stream [rad]
        self._traj: tuple[wire.Trajectory, float] | None = None
        self._traj_id = 0
        self._traj_state = wire.TRAJ_NONE
        self._seq = 0
        self.accepted = 0  # goals handed to the stream
        self.refused = 0  # goals from a client without the lease (or read-only)
        self.bad = 0  # payloads that failed to decode or check
        self.on_state: list[Callable[[State], None]] = []  # e.g. the ROS bridge

    # ------------------------------------------------------------------ lifecycle

    def open(self, session: Any) -> Server:
        """Declare the queryables, subscribers and the state publisher on ``session``; start
        the publisher and watchdog threads."""
        self._session = session
        p = self.prefix
        self._state_pub = session.declare_publisher(f"{p}/state")
        self._entities += [
            self._state_pub,
            session.declare_queryable(f"{p}/info", self._on_info),
            session.declare_queryable(f"{p}/control", self._on_control),
            session.declare_queryable(f"{p}/trajectory", self._on_trajectory),
            session.declare_subscriber(f"{p}/goal", self._on_goal),
            session.declare_subscriber(f"{p}/alive", self._on_alive),
        ]
        for target, name in ((self._publish_loop, "armik-serve-state"),
                             (self._watchdog_loop, "armik-serve-watchdog")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def close(self) -> None:
        """Stop the threads (joined) and undeclare every entity."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=5.0)
        for e in reversed(self._entities):
            try:
                e.undeclare()
            except Exception:  # the session may be closing already
                pass
        self._entities.clear()

    def __enter__(self) -> Server:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ info

    def info(self) -> dict[str, Any]:
        """What a client needs: model, joint names (servo order), rate, modes, deadlines."""
        o = self.options
        return {"armik": 1, "name": o.name, "model": o.model, "joints": list(self.joints),
                "stream_hz": 1.0 / self.stream.period, "read_only": o.read_only,
                "hold": o.hold, "deadline_s": o.deadline_s, "watchdog_s": o.watchdog_s}

    def _on_info(self, query: Any) -> None:
        query.reply(query.key_expr, json.dumps(self.info()).encode())

    # ------------------------------------------------------------------ goals

    def command(self, client: str, q: np.ndarray, *, implicit_lease: bool = False) -> str:
        """Hand goal ``q`` [rad] (servo order, finite: checked by the decoder) from ``client``
        to the stream if it holds the lease (``implicit_lease``: take it if free, as a ROS node
        does, and switch torque on with a soft start). Returns "" or why it was refused."""
        now = self.clock()
        with self._lock:
            self.lease.seen(client, now)
            if self.options.read_only:
                self.refused += 1
                return "the server is read-only"
            fresh = False
            if implicit_lease and not self.lease.holds(client):
                if not self.lease.acquire(client, now):
                    self.refused += 1
                    return "another client commands the arm"
                self._taken(client)
                fresh = not self._estopped
            if not self.lease.holds(client):
                self.refused += 1
                return "another client commands the arm" if self.lease.holder else \
                    "take the lease first"
            if self._traj is not None:  # a new goal ends a trajectory
                self._traj = None
                self._traj_state = wire.TRAJ_ABORTED
            self._goal = np.array(q, dtype=np.float64)
            self.accepted += 1
        self.stream.command(q)
        if fresh and not self.stream.arm.torque_on:
            # a ROS node taking a free arm: torque on, soft start (never after an emergency
            # stop: only an armik client's explicit torque request lifts that)
            self.stream.request_torque(True)
        return ""

    def command_by_name(self, client: str, names: Sequence[str], positions: np.ndarray) -> str:
        """A goal by joint name (a ROS /joint_command; finite, checked by the decoder): every
        name must be one of the served joints (else the whole goal is refused, and the reply
        names the joints that exist); joints not named keep their last goal (or where they
        stand). Takes the lease if it is free (see :meth:`command`). Returns "" or why not."""
        index = {n: k for k, n in enumerate(self.joints)}
        unknown = [n for n in names if n not in index]
        if unknown:
            why = (f"unknown joint {unknown[0][:40]!r} (this arm has "
                   f"{', '.join(self.joints)})")
            self._bad(f"/joint_command refused: {why}")
            return why
        with self._lock:
            goal = None if self._goal is None else self._goal.copy()
        if goal is None:
            goal = self.stream.present()
            if goal is None:
                return "no present pose yet"
        for n, v in zip(names, positions):
            goal[index[n]] = float(v)
        return self.command(client, goal, implicit_lease=True)

    def _on_goal(self, sample: Any) -> None:
        try:
            goal = wire.decode_goal(bytes(sample.payload), len(self.joints))
        except WireError as err:
            self._bad(f"goal refused: {err}")
            return
        self.command(goal.client, goal.q)

    def _on_alive(self, sample: Any) -> None:
        try:
            client = wire.decode_alive(bytes(sample.payload))
        except WireError:
            self._bad("")
            return
        with self._lock:
            self.lease.seen(client, self.clock())

    def _bad(self, text: str) -> None:
        with self._lock:
            self.bad += 1
            n = self.bad
        if text and (n <= 3 or n % 100 == 0):
            log.warning("armik serve: %s (%d bad payloads so far)", text, n)

    # ------------------------------------------------------------------ control

    def _taken(self, client: str) -> None:
        """``client`` now holds the lease (under _lock): the arm is commanded again."""
        self._holding_since = None
        self._torque_off_sent = False
        log.info("armik serve: client %s commands the arm", client[:8])

    def control(self, req: dict[str, Any]) -> dict[str, Any]:
        """One control request (already shape-checked by :func:`wire.decode_control`)."""
        op, client = req["op"], req["client"]
        now = self.clock()
        stream = self.stream
        with self._lock:
            self.lease.seen(client, now)
            if op == "estop":  # anyone may stop the arm
                pass
            elif op == "release":
                if self.lease.release(client):
                    self._start_holding(now, f"client {client[:8]} released the arm")
                return {"ok": True}
            elif op in ("lease", "torque", "follow"):
                if self.options.read_only:
                    return {"ok": False, "message": "the server is read-only (--read-only): "
                            "observing only"}
                if op == "lease":
                    if not self.lease.acquire(client, now):
                        return {"ok": False, "message": f"client {self.lease.holder[:8]} "
                                "commands the arm; observing"}
                    self._taken(client)
                    return {"ok": True}
                if not self.lease.holds(client):
                    return {"ok": False, "message": "take the lease first"}
            else:
                return {"ok": False, "message": f"unknown op {op[:20]!r}"}
        if op == "estop":
            with self._lock:
                self._estopped = True
            stream.emergency_stop()
            stream.notice(f"emergency stop from client {client[:8]}")
            return {"ok": True}
        on = req.get("on")
        if not isinstance(on, bool):
            return {"ok": False, "message": f"{op}: 'on' must be true or false"}
        if op == "torque":
            if on:
                present = stream.present()
                if present is None:
                    return {"ok": False, "message": "no present pose yet; try again"}
                if stream.state not in (StreamState.RUNNING, StreamState.LIMP):
                    return {"ok": False, "message": f"the stream is {stream.state.value}"}
                with self._lock:
                    goal = self._goal
                    self._torque_off_sent = False
                    self._estopped = False
                stream.command(present if goal is None else goal)
            stream.request_torque(on)
        else:
            stream.follow(on)
            if not on and (present := stream.present()) is not None:
                stream.command(present)
        return {"ok": True}

    def _on_control(self, query: Any) -> None:
        payload = query.payload
        try:
            req = wire.decode_control(b"" if payload is None else bytes(payload))
        except WireError as err:
            self._bad(f"control refused: {err}")
            reply: dict[str, Any] = {"ok": False, "message": str(err)}
        else:
            reply = self.control(req)
        query.reply(query.key_expr, json.dumps(reply).encode())

    # ------------------------------------------------------------------ trajectories

    def _on_trajectory(self, query: Any) -> None:
        payload = query.payload
        try:
            traj = wire.decode_trajectory(b"" if payload is None else bytes(payload),
                                          len(self.joints))
        except WireError as err:
            self._bad(f"trajectory refused: {err}")
            reply: dict[str, Any] = {"ok": False, "message": str(err)}
        else:
            reply = self.play(traj)
        query.reply(query.key_expr, json.dumps(reply).encode())

    def play(self, traj: wire.Trajectory) -> dict[str, Any]:
        """Play ``traj`` from now (its client must hold the lease); the player thread samples it
        at the stream period and hands each pose to the stream."""
        now = self.clock()
        with self._lock:
            self.lease.seen(traj.client, now)
            if self.options.read_only:
                return {"ok": False, "message": "the server is read-only"}
            if not self.lease.holds(traj.client):
                self.refused += 1
                return {"ok": False, "message": "take the lease first"}
            self._traj = (traj, now)
            self._traj_id = traj.traj_id
            self._traj_state = wire.TRAJ_PLAYING
        t = threading.Thread(target=self._play_loop, args=(traj,), name="armik-serve-traj",
                             daemon=True)
        t.start()
        return {"ok": True, "duration": float(traj.times[-1])}

    def _play_loop(self, traj: wire.Trajectory) -> None:
        period = self.stream.period
        times, Q = traj.times, traj.q
        while not self._stop.is_set():
            with self._lock:
                current = self._traj
                if current is None or current[0] is not traj:
                    return  # replaced, aborted by a goal or by the holder's silence
                t0 = current[1]
                if not self.lease.holds(traj.client):
                    self._traj, self._traj_state = None, wire.TRAJ_ABORTED
                    return
            t = self.clock() - t0
            k = int(np.searchsorted(times, t, side="right"))
            if k >= len(times):
                q = Q[-1]
            else:
                a = (t - times[k - 1]) / (times[k] - times[k - 1])
                q = Q[k - 1] + a * (Q[k] - Q[k - 1])
            with self._lock:
                self._goal = np.array(q)
            self.stream.command(q)
            if k >= len(times):
                self._settle(traj, Q[-1])
                with self._lock:
                    if self._traj is not None and self._traj[0] is traj:
                        self._traj, self._traj_state = None, wire.TRAJ_DONE
                return
            self._stop.wait(period)

    def _settle(self, traj: wire.Trajectory, final: np.ndarray) -> None:
        """Wait until the stream has written the final pose (on a busy host a late cycle makes
        the gate trim a step and the arm trails by a few cycles), counted in stream cycles: at
        most 2 s worth of them (as :class:`armik.hardware.player.Player` does), and 30 s of
        wall clock for a stream that stops cycling. A trajectory replaced or aborted meanwhile
        ends the wait."""
        stream = self.stream
        budget = max(1, math.ceil(2.0 / stream.period))
        start = stream.stats().cycles
        deadline = self.clock() + 30.0
        while (not self._stop.is_set() and stream.state is StreamState.RUNNING
               and not stream.sent_goal(final)):
            with self._lock:
                if self._traj is None or self._traj[0] is not traj:
                    return
            if stream.stats().cycles - start >= budget or self.clock() > deadline:
                return
            self._stop.wait(stream.period)

    # ------------------------------------------------------------------ watchdog

    def _start_holding(self, now: float, why: str) -> None:
        """No client commands any more (under _lock): hold the pose where the arm stands."""
        if self._traj is not None:
            self._traj, self._traj_state = None, wire.TRAJ_ABORTED
        self._holding_since = now
        present = self.stream.present()
        if present is not None:
            self._goal = present
            self.stream.command(present)
        if not self.stream.arm.torque_on:
            tail = "; torque is off"
        elif self.options.hold:
            tail = " (--hold: torque stays on)"
        else:
            tail = f"; torque goes off in {self.options.watchdog_s:g} s unless a client commands"
        self.stream.notice(f"{why}: holding the pose{tail}")
        log.warning("armik serve: %s: holding the pose%s", why, tail)

    def check_clients(self) -> None:
        """One watchdog round: a holder past the deadline loses the lease and the arm holds;
        no commanding client for ``watchdog_s`` after that and torque goes off (unless
        ``hold``)."""
        now = self.clock()
        torque_off = False
        with self._lock:
            gone = self.lease.expire(now)
            if gone:
                self._start_holding(now, f"client {gone[:8]} silent for more than "
                                    f"{self.options.deadline_s:g} s")
            since = self._holding_since
            if (since is not None and not self.options.hold and not self._torque_off_sent
                    and now - since > self.options.watchdog_s):
                self._torque_off_sent = torque_off = True
        if torque_off and self.stream.arm.torque_on:
            self.stream.request_torque(False)
            self.stream.notice(f"no commanding client for {self.options.watchdog_s:g} s after "
                               "the hold: torque off")
            log.warning("armik serve: no commanding client: torque off")

    def _watchdog_loop(self) -> None:
        while not self._stop.wait(0.05):
            self.check_clients()

    # ------------------------------------------------------------------ state

    def state(self) -> State:
        """The state to publish now."""
        s = self.stream
        stats = s.stats()
        stamped = s.present_stamped()
        present = None if stamped is None else stamped[1]
        # stamped when the servos were read (what /joint_states' header means), not published
        read_ago = 0.0 if stamped is None else max(0.0, s.clock() - stamped[0])
        st = s.state
        flags = 0
        if st is StreamState.RUNNING:
            flags |= wire.FLAG_TORQUE
        if s.torque is Torque.FOLLOW:
            flags |= wire.FLAG_FOLLOW
        if self.options.read_only:
            flags |= wire.FLAG_READ_ONLY
        with self._lock:
            if self._holding_since is not None:
                flags |= wire.FLAG_HOLDING
            self._seq += 1
            seq, holder = self._seq, self.lease.holder
            traj_id, traj_state = self._traj_id, self._traj_state
        return State(seq=seq, t_ns=int((self.wall() - read_ago) * 1e9), flags=flags,
                     stream=st.value,
                     traj_id=traj_id, traj_state=traj_state, holder=holder,
                     rate_hz=float(stats.rate_hz), latency_ms=float(stats.latency_ms),
                     q=np.zeros(0) if present is None else present, message=s.message)

    def _publish_loop(self) -> None:
        period = self.stream.period
        next_t = self.clock()
        while not self._stop.is_set():
            st = self.state()
            try:
                self._state_pub.put(wire.encode_state(st))
                for hook in self.on_state:
                    hook(st)
            except Exception as err:  # a closing session; the loop ends with _stop
                log.debug("state publish failed: %s", err)
            next_t += period
            delay = next_t - self.clock()
            if delay < -period:  # late by more than a cycle: start again from now, no burst
                next_t = self.clock()
                delay = 0.0
            self._stop.wait(max(0.0, delay))

"""A served arm seen from a client: :class:`RemoteArm` (servo order, the wire) and
:class:`RemoteLink`, an :class:`armik.control.io.ArmLink` in the model's q layout, so
``armik mirror --remote`` and the viewer use a served arm exactly as a local port.

The client connects to one endpoint (listening nowhere, no scouting), reads the server's
``info``, follows its ``state``, and sends a heartbeat ten times a second so the server knows it
is alive. Commanding needs the lease (:meth:`RemoteArm.take_lease`); without it the client
observes. The server checks everything again: the client is a convenience, not a safety layer.
"""

from __future__ import annotations

import json
import math
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armik.control.io import LinkStatus
from armik.errors import ArmikError, BusError, ConfigError
from armik.net import session as zs
from armik.net import wire
from armik.net.ros import WireError
from armik.net.wire import State

#: Heartbeat period [s]; the server's deadline is several of these.
HEARTBEAT_S = 0.1
#: No state from the server for this long and the link counts as down [s].
STATE_TIMEOUT_S = 2.0


class RemoteArm:
    """``endpoint``: the server's locator (``tcp/HOST:PORT``); ``name``: the served arm (None:
    the only one there); ``config``: a Zenoh JSON5 file (TLS, user/password); ``option``: the
    command-line option that gave the endpoint (``--remote``, ``--follower-remote``...), named
    in errors."""

    def __init__(self, endpoint: str, *, name: str | None = None, config: Path | None = None,
                 timeout_s: float = 10.0, clock: Callable[[], float] = time.monotonic,
                 option: str = "--remote") -> None:
        zs.parse_endpoint(endpoint, option)
        self.option = option  # the command-line option naming the endpoint (for messages)
        self.endpoint = endpoint
        self.name = name
        self.config_path = config
        self.timeout_s = timeout_s
        self.clock = clock
        self.client = secrets.token_hex(wire.CLIENT_ID_SIZE)
        self.info: dict[str, Any] = {}
        self.joints: tuple[str, ...] = ()
        self.period = 0.01
        self._session: Any = None
        self._entities: list[Any] = []
        self._lock = threading.Lock()
        self._state: State | None = None
        self._state_t = 0.0
        self._states = 0
        self._seq = 0
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None
        self.leased = False
        self._lease_t = 0.0
        self.notice = ""  # the latest client-side event worth showing ("" if none)
        self.prefix = ""
        self.on_state: Callable[[State], None] | None = None

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> RemoteArm:
        """Connect, read ``info`` (waiting up to ``timeout_s``), follow the state, start the
        heartbeat. BusError (one line) if no link to the endpoint is made within ``timeout_s``
        (nothing there, or the server refused us: TLS, user/password) or no armik server
        answers on it."""
        config = zs.peer_config(zs.load_config(self.config_path), listen=[],
                                connect=[self.endpoint])
        deadline = self.clock() + self.timeout_s
        self._session = zs.connect_session(config, self.endpoint, self.timeout_s)
        try:
            self._read_info(max(deadline, self.clock() + 1.0))
        except BaseException:
            self._session.close()
            raise
        p = self.prefix
        self._entities.append(self._session.declare_subscriber(f"{p}/state", self._on_state))
        self._goal_pub = self._session.declare_publisher(f"{p}/goal")
        self._alive_pub = self._session.declare_publisher(f"{p}/alive")
        self._entities += [self._goal_pub, self._alive_pub]
        self._beat = threading.Thread(target=self._heartbeat, name="armik-remote-alive",
                                      daemon=True)
        self._beat.start()
        return self

    def _read_info(self, deadline: float) -> None:
        selector = f"armik/{self.name or '*'}/info"
        found: list[dict[str, Any]] = []
        while not found:
            for reply in self._session.get(selector, timeout=1.0):
                if reply.ok is None:
                    continue
                try:
                    info = json.loads(bytes(reply.ok.payload)[:65536].decode())
                    joints = [str(j) for j in info["joints"]][:wire.MAX_SERVOS]
                    float(info["stream_hz"])
                except (ValueError, KeyError, TypeError):
                    continue
                if joints:
                    info["joints"] = joints
                    found.append(info)
            if not found and self.clock() > deadline:
                raise BusError(f"no armik server answered at {self.endpoint} within "
                               f"{self.timeout_s:g} s; start 'armik serve' there (and check "
                               "the endpoint)")
            if not found:
                time.sleep(0.2)  # no route yet: a get returns at once
        names = sorted({str(i["name"]) for i in found})
        if len(names) > 1:
            raise ConfigError(f"{len(names)} arms are served at {self.endpoint}: "
                              f"{', '.join(names)}", field=f"{self.option}-name",
                              hint=f"pick one with {self.option}-name")
        self.info = found[0]
        self.name = names[0]
        self.prefix = f"armik/{self.name}"
        self.joints = tuple(self.info["joints"])
        hz = float(self.info["stream_hz"])
        self.period = 1.0 / hz if math.isfinite(hz) and 1.0 <= hz <= 2000.0 else 0.01

    def close(self, *, torque_off: bool = True) -> None:
        """Leave: stop the heartbeat, then torque off if we command and ``torque_off``, release
        the lease, close the session."""
        if self._session is None:
            return
        self._stop.set()
        if self._beat is not None:
            self._beat.join(timeout=10.0)
        try:
            if self.leased:
                self.leased = False
                if torque_off:
                    self.control("torque", on=False)
                self.control("release")
        except ArmikError:
            pass  # the server's watchdog makes the arm safe without us
        for e in reversed(self._entities):
            try:
                e.undeclare()
            except Exception:
                pass
        self._session.close()
        self._session = None

    def __enter__(self) -> RemoteArm:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ state

    def _on_state(self, sample: Any) -> None:
        try:
            st = wire.decode_state(bytes(sample.payload))
        except WireError:
            return  # not trusted either way: a malformed state is not shown
        with self._lock:
            self._state = st
            self._state_t = self.clock()
            self._states += 1
        hook = self.on_state
        if hook is not None:
            hook(st)

    def state(self) -> State | None:
        """The latest state from the server, or None before the first."""
        with self._lock:
            return self._state

    def state_age(self) -> float:
        """Seconds since the last state arrived (infinite before the first)."""
        with self._lock:
            return math.inf if self._state is None else self.clock() - self._state_t

    def present(self) -> np.ndarray | None:
        """The served arm's present pose [rad] in servo order, or None before the first read."""
        st = self.state()
        if st is None or st.q.size != len(self.joints):
            return None
        return st.q.copy()

    def present_stamped(self) -> tuple[float, np.ndarray] | None:
        """``(t, q)``: the present pose [rad] in servo order and when the server read it
        (server wall time [s]), or None before the first read."""
        st = self.state()
        if st is None or st.q.size != len(self.joints):
            return None
        return st.t_ns * 1e-9, st.q.copy()

    def read(self) -> np.ndarray | None:
        """:class:`armik.control.io.JointSource` in servo order (the same as :meth:`present`):
        with :meth:`send` a served arm is a JointSink/JointSource pair, e.g. a teleop
        follower on another computer."""
        return self.present()

    def wait_present(self, timeout_s: float = 10.0) -> np.ndarray:
        """The present pose, waiting up to ``timeout_s`` for the first one (BusError)."""
        deadline = self.clock() + timeout_s
        while (q := self.present()) is None:
            if self.clock() > deadline:
                raise BusError(f"no state from the armik server at {self.endpoint} within "
                               f"{timeout_s:g} s")
            time.sleep(0.01)
        return q

    def wait_torque(self, on: bool, timeout_s: float = 10.0) -> None:
        """Wait until the served state says torque is ``on`` and two more states followed (the
        soft start from where the servos stood has settled on the goal); BusError if not within
        ``timeout_s``."""
        deadline = self.clock() + timeout_s
        first = None
        while True:
            st = self.state()
            if st is not None and st.torque_on == on:
                first = st.seq if first is None else first
                if st.seq >= first + 2:
                    return
            if self.clock() > deadline:
                why = "" if st is None or not st.message else f" ({st.message})"
                raise BusError(f"the served arm did not switch torque {'on' if on else 'off'} "
                               f"within {timeout_s:g} s{why}")
            time.sleep(self.period / 2)

    # ------------------------------------------------------------------ commands

    def control(self, op: str, **fields: Any) -> dict[str, Any]:
        """One control request; the server's reply (``ok``, ``message``). BusError if none
        arrives within 5 s."""
        body = json.dumps({"op": op, "client": self.client, **fields}).encode()
        for reply in self._session.get(f"{self.prefix}/control", payload=body, timeout=5.0):
            if reply.ok is not None:
                try:
                    out = json.loads(bytes(reply.ok.payload)[:4096].decode())
                except ValueError:
                    continue
                if isinstance(out, dict):
                    return out
        raise BusError(f"the armik server at {self.endpoint} did not answer '{op}'")

    def take_lease(self) -> str:
        """Ask to command the arm; "" when granted, else the server's reason (we observe)."""
        out = self.control("lease")
        self.leased = bool(out.get("ok"))
        self._lease_t = self.clock()
        return "" if self.leased else str(out.get("message", "refused"))

    def _check_lease(self) -> None:
        """We command but the server says another holder (or none): our heartbeats were late
        (a stalled host or network) and the server held the arm. Take the lease again if it is
        free; torque stays as the server left it (off after its watchdog: T switches it on)."""
        st = self.state()
        if (not self.leased or st is None or st.holder == self.client
                or self.state_age() > 1.0 or self.clock() - self._lease_t < 1.0):
            return
        why = self.take_lease()
        self.notice = ("the server held the arm (our heartbeats were late); commanding again"
                       if not why else f"lost the lease: {why}")

    def send(self, q_servo: np.ndarray) -> None:
        """A goal pose [rad] in servo order (the server refuses it unless we hold the lease)."""
        q = np.asarray(q_servo, dtype=np.float64).reshape(-1)
        if q.shape != (len(self.joints),) or not np.all(np.isfinite(q)):
            raise ValueError(f"expected {len(self.joints)} finite joint values")
        self._seq += 1
        self._goal_pub.put(wire.encode_goal(self.client, self._seq, q))

    def upload(self, traj_id: int, times: np.ndarray, q: np.ndarray) -> float:
        """Send a timed trajectory (``times`` [s] from 0, ``q`` (m, n) [rad]) to play now;
        returns its duration [s]. ArmikError with the server's reason if refused."""
        body = wire.encode_trajectory(self.client, traj_id, times, q)
        for reply in self._session.get(f"{self.prefix}/trajectory", payload=body, timeout=10.0):
            if reply.ok is None:
                continue
            try:
                out = json.loads(bytes(reply.ok.payload)[:4096].decode())
                ok, message = bool(out.get("ok")), str(out.get("message", ""))[:200]
                duration = float(out["duration"]) if ok else math.nan
            except (ValueError, KeyError, TypeError, AttributeError):
                continue
            if not ok:
                raise ArmikError(f"the armik server refused the trajectory: {message}")
            if math.isfinite(duration):
                return duration
        raise BusError(f"the armik server at {self.endpoint} did not answer the trajectory")

    def _heartbeat(self) -> None:
        beat = wire.encode_alive(self.client)
        k = 0
        while not self._stop.wait(HEARTBEAT_S):
            try:
                self._alive_pub.put(beat)
                k += 1
                if k % 10 == 0:
                    self._check_lease()
            except ArmikError as err:
                self.notice = str(err)
            except Exception:  # closing
                return


class RemoteLink:
    """An :class:`armik.control.io.ArmLink` over a :class:`RemoteArm`: ``q_index[k]`` is where
    servo ``k``'s joint lives in the model's q (length ``dof``)."""

    def __init__(self, arm: RemoteArm, q_index: Sequence[int], dof: int) -> None:
        if len(q_index) != len(arm.joints):
            raise ValueError("one q index per served joint")
        self.arm = arm
        self.q_index = np.asarray(q_index, dtype=np.int64)
        self.dof = dof
        self._last_q: np.ndarray | None = None
        self._notice = ""
        self._following = False

    def start(self) -> None:
        """Take the lease and switch torque on (soft start), as a local mirror does; if another
        client commands, observe and say so."""
        why = self.arm.take_lease()
        if why:
            self._notice = f"observing: {why}"
            return
        self.arm.wait_present()
        if self._last_q is not None:
            self.arm.send(self._last_q[self.q_index])
        out = self.arm.control("torque", on=True)
        if not out.get("ok"):
            self._notice = str(out.get("message", ""))

    def send(self, q: np.ndarray) -> None:
        """The model's pose ``q`` (``dof`` entries) as the next goal (unless following or
        observing); returns at once."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (self.dof,) or not np.all(np.isfinite(q)):
            return
        self._last_q = q.copy()
        if self.arm.leased and not self._following:
            self.arm.send(q[self.q_index])

    def read(self) -> np.ndarray | None:
        """The model's pose with the served joints at their present positions."""
        stamped = self.read_stamped()
        return None if stamped is None else stamped[1]

    def read_stamped(self) -> tuple[float, np.ndarray] | None:
        """``(t, q)``: :meth:`read`'s pose and when the server read the servos [s]."""
        stamped = self.arm.present_stamped()
        if stamped is None:
            return None
        base = self._last_q.copy() if self._last_q is not None else np.zeros(self.dof)
        base[self.q_index] = stamped[1]
        return stamped[0], base

    def failure(self) -> str:
        """Why the link is down ("" while the server's state keeps arriving)."""
        age = self.arm.state_age()
        if age > STATE_TIMEOUT_S and self.arm.state() is not None:
            return (f"the armik server at {self.arm.endpoint} has been silent for "
                    f"{age:.1f} s")
        st = self.arm.state()
        if st is not None and st.stream == "stopped":
            return f"the served arm stopped: {st.message}"
        return ""

    def status(self) -> LinkStatus:
        """The served state for the HUD (no per-servo health over the wire yet)."""
        st = self.arm.state()
        if st is None:
            return LinkStatus(False, False, False, 0.0, float("nan"), starting=True,
                              message=self._notice or "connecting")
        down = self.failure()
        return LinkStatus(
            connected=not down and st.stream in ("running", "limp"),
            torque_on=st.torque_on, following=bool(st.flags & wire.FLAG_FOLLOW),
            rate_hz=st.rate_hz, latency_ms=st.latency_ms,
            message=down or self.arm.notice or self._notice or st.message,
            reconnecting=st.stream == "reconnecting", starting=st.stream == "idle")

    def set_torque(self, on: bool) -> None:
        """Torque on (soft start) or off, if we command."""
        if self.arm.leased:
            if on and self._last_q is not None:
                self.arm.send(self._last_q[self.q_index])
            self.arm.control("torque", on=on)

    def emergency_stop(self) -> None:
        """Torque off now (anyone may ask)."""
        self.arm.control("estop")

    def set_follow(self, on: bool) -> None:
        """Follow mode on the served arm (torque off, the pose follows the hand)."""
        if self.arm.leased:
            self._following = on
            self.arm.control("follow", on=on)

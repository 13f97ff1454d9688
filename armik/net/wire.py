"""armik's own messages over Zenoh, as pure encode/decode functions with size caps.

Keys, under ``armik/<arm>/`` (``<arm>`` is the served arm's name):

* ``info`` (queryable, JSON): the model, the servos' joint names in file order, the stream
  rate and whether the server is read-only;
* ``state`` (published every stream cycle, :class:`State`): the measured pose and the link's
  status;
* ``goal`` (subscribed, :func:`encode_goal`): a goal pose from the client holding the lease;
* ``alive`` (subscribed): a client's heartbeat, its 16-byte id;
* ``control`` (queryable, JSON in, JSON out): lease, release, torque, emergency stop;
* ``trajectory`` (queryable, :func:`encode_trajectory`): a timed trajectory to play.

Every decoder refuses (:class:`~armik.net.ros.WireError`) a payload that is too long, too
short, of the wrong magic, with too many joints or points, or with a value that is not finite.
Joint vectors are in servo (file) order, [rad] ([m] for a prismatic joint).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from armik.net.ros import WireError

#: Most servos an armik message may carry.
MAX_SERVOS = 64
#: Most points of a trajectory, and its longest duration [s].
MAX_POINTS = 100_000
MAX_DURATION_S = 3600.0
#: Largest JSON control request [bytes].
MAX_CONTROL = 4096
CLIENT_ID_SIZE = 16
MAX_MESSAGE = 240

_GOAL = struct.Struct("<4s16sQH")
_STATE = struct.Struct("<4sQqBBIB16sffH")
_TRAJ = struct.Struct("<4s16sIIH")
_ALIVE = struct.Struct("<4s16s")

#: Trajectory states in :attr:`State.traj_state`.
TRAJ_NONE, TRAJ_PLAYING, TRAJ_DONE, TRAJ_ABORTED = 0, 1, 2, 3

#: Stream states by their wire code (:class:`armik.hardware.stream.StreamState` values).
STREAM_STATES = ("idle", "running", "limp", "reconnecting", "stopped", "closed")

FLAG_TORQUE = 1
FLAG_FOLLOW = 2
FLAG_HOLDING = 4
FLAG_READ_ONLY = 8


def _floats(data: bytes, offset: int, n: int, what: str) -> np.ndarray:
    values = np.frombuffer(data, dtype="<f8", count=n, offset=offset).astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise WireError(f"{what}: a value is not a finite number")
    return values


def _client(raw: bytes) -> str:
    return raw.hex()


def encode_goal(client: str, seq: int, q: np.ndarray) -> bytes:
    """A goal pose ``q`` [rad] (servo order) from ``client`` (32 hex digits), number ``seq``."""
    q = np.asarray(q, dtype="<f8").reshape(-1)
    return _GOAL.pack(b"AKG1", bytes.fromhex(client), seq, q.size) + q.tobytes()


@dataclass(frozen=True)
class Goal:
    """A decoded goal: ``client`` id (hex), ``seq``, ``q`` [rad] in servo order."""

    client: str
    seq: int
    q: np.ndarray


def decode_goal(data: bytes, n_servos: int) -> Goal:
    """Decode an untrusted goal for an arm of ``n_servos``; WireError if it is not one."""
    if len(data) != _GOAL.size + 8 * n_servos:
        raise WireError(f"goal of {len(data)} bytes, expected {_GOAL.size + 8 * n_servos} "
                        f"({n_servos} joints)")
    magic, client, seq, n = _GOAL.unpack_from(data)
    if magic != b"AKG1" or n != n_servos:
        raise WireError(f"not a goal for {n_servos} joints")
    return Goal(_client(client), seq, _floats(data, _GOAL.size, n, "goal"))


def encode_alive(client: str) -> bytes:
    """A heartbeat of ``client``."""
    return _ALIVE.pack(b"AKH1", bytes.fromhex(client))


def decode_alive(data: bytes) -> str:
    """The client id of a heartbeat; WireError if it is not one."""
    if len(data) != _ALIVE.size or data[:4] != b"AKH1":
        raise WireError("not a heartbeat")
    return _client(_ALIVE.unpack(data)[1])


@dataclass(frozen=True)
class State:
    """One published state: ``seq``, server time ``t_ns`` [ns since the epoch], ``flags``
    (FLAG_*), the stream's state, the trajectory being played (``traj_id``, ``traj_state``),
    the lease ``holder`` (hex, "" if none), measured ``rate_hz`` [Hz] and ``latency_ms`` [ms],
    the present ``q`` [rad] (servo order; empty before the first read) and the last
    ``message``."""

    seq: int
    t_ns: int
    flags: int
    stream: str
    traj_id: int
    traj_state: int
    holder: str
    rate_hz: float
    latency_ms: float
    q: np.ndarray
    message: str = ""

    @property
    def torque_on(self) -> bool:
        """Whether the servos' torque is on."""
        return bool(self.flags & FLAG_TORQUE)


def encode_state(s: State) -> bytes:
    """The wire form of ``s``."""
    msg = s.message.encode("utf-8", "replace")[:MAX_MESSAGE]
    q = np.asarray(s.q, dtype="<f8").reshape(-1)
    holder = bytes.fromhex(s.holder) if s.holder else bytes(CLIENT_ID_SIZE)
    head = _STATE.pack(b"AKS1", s.seq, s.t_ns, s.flags, STREAM_STATES.index(s.stream),
                       s.traj_id, s.traj_state, holder, s.rate_hz, s.latency_ms, q.size)
    return head + q.tobytes() + struct.pack("<H", len(msg)) + msg


def decode_state(data: bytes) -> State:
    """Decode a state message; WireError if it is not one."""
    if len(data) < _STATE.size + 2 or len(data) > _STATE.size + 8 * MAX_SERVOS + 2 + MAX_MESSAGE:
        raise WireError(f"state of {len(data)} bytes")
    (magic, seq, t_ns, flags, code, traj_id, traj_state, holder, rate, lat,
     n) = _STATE.unpack_from(data)
    if magic != b"AKS1" or n > MAX_SERVOS or code >= len(STREAM_STATES):
        raise WireError("not a state message")
    end = _STATE.size + 8 * n
    if len(data) < end + 2:
        raise WireError("state message cut short")
    (m,) = struct.unpack_from("<H", data, end)
    if len(data) != end + 2 + m:
        raise WireError("state message of the wrong length")
    q = _floats(data, _STATE.size, n, "state")
    return State(seq, t_ns, flags, STREAM_STATES[code], traj_id, traj_state,
                 "" if holder == bytes(CLIENT_ID_SIZE) else holder.hex(), float(rate),
                 float(lat), q, data[end + 2:].decode("utf-8", "replace"))


def encode_trajectory(client: str, traj_id: int, times: np.ndarray, q: np.ndarray) -> bytes:
    """A timed trajectory: ``times`` (m,) [s] from its start, ``q`` (m, n) [rad]."""
    t = np.asarray(times, dtype="<f8").reshape(-1)
    Q = np.asarray(q, dtype="<f8").reshape(t.size, -1)
    return (_TRAJ.pack(b"AKT1", bytes.fromhex(client), traj_id, t.size, Q.shape[1])
            + t.tobytes() + Q.tobytes())


@dataclass(frozen=True)
class Trajectory:
    """A decoded trajectory: ``client``, ``traj_id``, ``times`` (m,) [s], ``q`` (m, n)."""

    client: str
    traj_id: int
    times: np.ndarray
    q: np.ndarray


def decode_trajectory(data: bytes, n_servos: int) -> Trajectory:
    """Decode an untrusted trajectory: 2..MAX_POINTS points, times from 0 strictly increasing
    up to MAX_DURATION_S, one finite value per servo. WireError says what is wrong."""
    if len(data) < _TRAJ.size:
        raise WireError("trajectory cut short")
    magic, client, traj_id, m, n = _TRAJ.unpack_from(data)
    if magic != b"AKT1":
        raise WireError("not a trajectory")
    if n != n_servos:
        raise WireError(f"trajectory for {n} joints; this arm has {n_servos}")
    if not 2 <= m <= MAX_POINTS:
        raise WireError(f"trajectory of {m} points (2..{MAX_POINTS})")
    if len(data) != _TRAJ.size + 8 * m * (1 + n):
        raise WireError(f"trajectory of {len(data)} bytes, expected {_TRAJ.size + 8 * m * (1 + n)}")
    times = _floats(data, _TRAJ.size, m, "trajectory times")
    q = _floats(data, _TRAJ.size + 8 * m, m * n, "trajectory poses").reshape(m, n)
    if times[0] != 0.0 or not np.all(np.diff(times) > 0):
        raise WireError("trajectory times must start at 0 and increase strictly")
    if times[-1] > MAX_DURATION_S:
        raise WireError(f"trajectory of {times[-1]:.0f} s (at most {MAX_DURATION_S:.0f} s)")
    return Trajectory(_client(client), traj_id, times, q)


def decode_control(data: bytes) -> dict[str, Any]:
    """An untrusted JSON control request: an object with a string ``op`` and a 32-hex-digit
    ``client``; WireError otherwise."""
    if len(data) > MAX_CONTROL:
        raise WireError(f"control request of {len(data)} bytes (at most {MAX_CONTROL})")
    try:
        req = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise WireError("control request is not JSON") from None
    if not isinstance(req, dict) or not isinstance(req.get("op"), str):
        raise WireError("control request without an 'op'")
    client = req.get("client")
    if not isinstance(client, str) or len(client) != 2 * CLIENT_ID_SIZE:
        raise WireError("control request without a client id")
    try:
        bytes.fromhex(client)
    except ValueError:
        raise WireError("control request's client id is not hex") from None
    return req

"""armik's own messages: round trips drawn by hypothesis, and every malformed payload refused
with WireError (never another exception, never a value that is not finite)."""

from __future__ import annotations

import json
import math
import re
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armik.net import wire
from armik.net.ros import WireError

CLIENT = "0123456789abcdef0123456789abcdef"
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@given(st.lists(finite, min_size=1, max_size=wire.MAX_SERVOS), st.integers(0, 2**64 - 1))
def test_goal_round_trip(values, seq):
    q = np.array(values)
    g = wire.decode_goal(wire.encode_goal(CLIENT, seq, q), len(values))
    assert g.client == CLIENT and g.seq == seq
    np.testing.assert_array_equal(g.q, q)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_goal_that_is_not_finite_is_refused(bad):
    data = wire.encode_goal(CLIENT, 1, np.array([0.1, bad, 0.3]))
    with pytest.raises(WireError, match="not a finite number"):
        wire.decode_goal(data, 3)


def test_a_goal_for_another_arm_size_is_refused():
    data = wire.encode_goal(CLIENT, 1, np.zeros(4))
    with pytest.raises(WireError, match=r"goal of 62 bytes, expected 54 \(3 joints\)"):
        wire.decode_goal(data, 3)
    # the right length but a count field that lies
    forged = bytearray(wire.encode_goal(CLIENT, 1, np.zeros(3)))
    forged[28:30] = struct.pack("<H", 60000)
    with pytest.raises(WireError, match="not a goal for 3 joints"):
        wire.decode_goal(bytes(forged), 3)


@given(st.binary(max_size=300), st.integers(1, 8))
@settings(max_examples=300)
def test_fuzzed_bytes_never_decode_to_a_goal_that_is_not_finite(data, n):
    try:
        g = wire.decode_goal(data, n)
    except WireError:
        return
    assert g.q.shape == (n,) and np.all(np.isfinite(g.q))


@given(st.lists(finite, max_size=8), st.integers(0, 2**63 - 1), st.text(max_size=300),
       st.sampled_from(wire.STREAM_STATES), st.integers(0, 15), st.booleans())
def test_state_round_trip(values, seq, message, stream, flags, held):
    s = wire.State(seq=seq, t_ns=1_700_000_000_123_456_789, flags=flags, stream=stream,
                   traj_id=7, traj_state=wire.TRAJ_PLAYING, holder=CLIENT if held else "",
                   rate_hz=99.5, latency_ms=1.25, q=np.array(values), message=message)
    d = wire.decode_state(wire.encode_state(s))
    assert (d.seq, d.t_ns, d.flags, d.stream, d.traj_id, d.traj_state, d.holder) == (
        seq, s.t_ns, flags, stream, 7, wire.TRAJ_PLAYING, CLIENT if held else "")
    assert d.rate_hz == 99.5 and d.latency_ms == 1.25
    np.testing.assert_array_equal(d.q, np.array(values, dtype=float))
    # the message is cut to MAX_MESSAGE bytes of UTF-8 (a cut character shows as U+FFFD)
    assert message.encode()[:wire.MAX_MESSAGE].decode("utf-8", "replace") == d.message


@given(st.binary(max_size=400))
@settings(max_examples=300)
def test_fuzzed_state_bytes_raise_only_wire_errors(data):
    try:
        wire.decode_state(data)
    except WireError:
        pass


def _traj(times, q):
    return wire.encode_trajectory(CLIENT, 5, np.asarray(times, float), np.asarray(q, float))


def test_trajectory_round_trip_and_caps():
    t = np.array([0.0, 0.5, 1.25])
    Q = np.arange(9.0).reshape(3, 3) / 10
    tr = wire.decode_trajectory(_traj(t, Q), 3)
    assert tr.client == CLIENT and tr.traj_id == 5
    np.testing.assert_array_equal(tr.times, t)
    np.testing.assert_array_equal(tr.q, Q)
    with pytest.raises(WireError, match="start at 0 and increase strictly"):
        wire.decode_trajectory(_traj([0.0, 0.5, 0.5], Q), 3)
    with pytest.raises(WireError, match="start at 0"):
        wire.decode_trajectory(_traj([0.1, 0.5, 0.7], Q), 3)
    with pytest.raises(WireError, match="not a finite number"):
        wire.decode_trajectory(_traj(t, np.where(Q == 0.4, np.nan, Q)), 3)
    with pytest.raises(WireError, match="at most 3600 s"):
        wire.decode_trajectory(_traj([0.0, 4000.0, 5000.0], Q), 3)
    with pytest.raises(WireError, match="this arm has 4"):
        wire.decode_trajectory(_traj(t, Q), 4)
    with pytest.raises(WireError, match=re.escape("(2..100000)")):
        wire.decode_trajectory(_traj([0.0], Q[:1]), 3)


def test_a_trajectory_claiming_a_huge_point_count_is_refused_before_any_allocation():
    head = struct.pack("<4s16sIIH", b"AKT1", bytes.fromhex(CLIENT), 1, 2**32 - 1, 3)
    with pytest.raises(WireError, match="trajectory of 4294967295 points"):
        wire.decode_trajectory(head + bytes(64), 3)
    head = struct.pack("<4s16sIIH", b"AKT1", bytes.fromhex(CLIENT), 1, 50_000, 3)
    with pytest.raises(WireError, match="trajectory of 94 bytes, expected 1600030"):
        wire.decode_trajectory(head + bytes(64), 3)


@given(st.binary(max_size=500), st.integers(1, 6))
@settings(max_examples=300)
def test_fuzzed_trajectory_bytes_raise_only_wire_errors(data, n):
    try:
        tr = wire.decode_trajectory(data, n)
    except WireError:
        return
    assert np.all(np.isfinite(tr.q)) and np.all(np.diff(tr.times) > 0)


def test_control_requests_are_shape_checked():
    ok = json.dumps({"op": "lease", "client": CLIENT}).encode()
    assert wire.decode_control(ok) == {"op": "lease", "client": CLIENT}
    cases = [
        (b"\xff\xfe", "not JSON"),
        (b"[1, 2]", "without an 'op'"),
        (json.dumps({"op": 3, "client": CLIENT}).encode(), "without an 'op'"),
        (json.dumps({"op": "lease"}).encode(), "without a client id"),
        (json.dumps({"op": "lease", "client": "zz" * 16}).encode(), "not hex"),
        (b"[" * 100_000, "at most 4096"),
        (b"[" * 4000, "not JSON"),  # deep nesting: refused, no RecursionError escapes
    ]
    for data, match in cases:
        with pytest.raises(WireError, match=match):
            wire.decode_control(data)


def test_heartbeat_round_trip_and_refusal():
    assert wire.decode_alive(wire.encode_alive(CLIENT)) == CLIENT
    with pytest.raises(WireError, match="not a heartbeat"):
        wire.decode_alive(b"AKH1" + bytes(15))


def test_a_state_with_a_pose_that_is_not_finite_is_refused():
    s = wire.State(seq=1, t_ns=0, flags=0, stream="running", traj_id=0, traj_state=0,
                   holder="", rate_hz=math.nan, latency_ms=math.nan,
                   q=np.array([0.1, math.nan, 0.2]))
    with pytest.raises(WireError, match="state: a value is not a finite number"):
        wire.decode_state(wire.encode_state(s))
    ok = wire.decode_state(wire.encode_state(wire.State(**{**s.__dict__, "q": np.zeros(3)})))
    assert math.isnan(ok.rate_hz)  # NaN figures (nothing measured yet) are fine

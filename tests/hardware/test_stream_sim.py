"""The streaming loop against sim/: mirroring follows, every goal is safe, faults stop it."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import armik
from armik.hardware.arm import Arm
from armik.hardware.link import HardwareLink
from armik.hardware.stream import Stream, StreamState
from sim import CorruptCrc, HardwareFault

from .conftest import sim_for, wait_for

pytestmark = pytest.mark.timeout(90)
GOAL = 116


def goal_writes(bus, servo_id, since=0):
    return [e.value for e in list(bus.log)[since:]
            if e.servo_id == servo_id and e.address == GOAL and e.name in ("SYNC_WRITE", "WRITE")]


def fast(cfg, hz=500.0):
    return dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, stream_hz=hz))


@pytest.fixture
def desk(desk_cfg, catalog, serve):
    """A connected desk arm on a sim bus, streaming with torque on, and its link."""
    model = armik.load_model("desk_arm")
    bus = sim_for(desk_cfg)
    port = serve(bus)
    # generous retries: the sim shares this process's GIL on a busy 2-core host
    with Arm(desk_cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=5) as stream:
        index = [model.joint_slice(s.joint).start for s in desk_cfg.servos]
        wait_for(lambda: stream.stats().cycles > 2, 5.0, "the stream to run")
        yield bus, arm, stream, HardwareLink(stream, index, model.dof)


def test_mirroring_follows(desk):
    bus, arm, stream, link = desk
    q = np.array([0.3, -0.4, 0.5, 0.2, 0.01])
    expected = np.round(arm.tick_map.to_ticks(q)).astype(int)
    for _ in range(400):  # the viewer sends every frame
        link.send(q)
        if stream.last_sent is not None and np.array_equal(stream.last_sent, expected):
            break
        time.sleep(0.01)
    wait_for(lambda: all(bus.servo(s.id).read_register("Goal Position") == expected[k]
                         for k, s in enumerate(arm.servos)), 5.0, "goals to reach the sim")
    # the sim log holds the stream of goals: soft start first, then each step bounded
    log11 = goal_writes(bus, 11)
    assert log11[-1] == expected[0] and len(log11) > 10
    steps = np.abs(np.diff(log11))
    assert steps.max() <= arm.gate.max_step[0]
    # soft start: 30 deg/s, i.e. 3 ticks per 10 ms cycle, well under the joint's 13
    # (a watchdog re-arm after a host stall may take one full-size step toward where it stopped)
    assert arm.gate.max_step[0] == 13 and np.median(steps[steps > 0]) == 3
    # a pose for another model never reaches the servos
    link.send(np.zeros(3))
    assert stream.message.startswith("ignored a pose with 3 values")
    # and the present pose read back follows the servos
    wait_for(lambda: np.allclose(link.read(), q, atol=2e-3), 5.0, "present pose")
    st_ = link.status()
    # measured, and never above the file's 100 Hz (rates are benchmarked, not tested: how far
    # under it a loaded host falls is not this test's business, nor how long a cycle takes)
    assert st_.connected and st_.torque_on and 0 < st_.rate_hz < 110
    assert st_.latency_ms > 0 and math.isfinite(st_.latency_ms)


def test_present_poses_carry_the_time_they_were_read(desk):
    _bus, arm, stream, _link = desk
    wait_for(lambda: stream.present_stamped() is not None, 5.0, "a first read")
    t1, q1 = stream.present_stamped()
    assert t1 <= stream.clock()
    assert q1.shape == stream.present().shape == (len(arm.ids),)
    c = stream.stats().cycles
    wait_for(lambda: stream.stats().cycles >= c + 2, 10.0, "two more cycles")
    t2, _ = stream.present_stamped()
    assert t1 < t2 <= stream.clock()  # a later read, stamped when it was read, not asked for


def test_torque_keys_and_follow_mode(desk):
    bus, arm, _stream, link = desk
    link.emergency_stop()
    assert not any(bus.servo(i).torque_on for i in arm.ids)
    assert not link.status().torque_on
    link.set_follow(True)
    bus.servo(12).move_by_hand(-341)  # about -30 deg by hand
    wait_for(lambda: abs(link.read()[1] - np.radians(-341 * 360 / 4096)) < 2e-3, 5.0, "follow")
    link.set_follow(False)
    link.set_torque(True)
    wait_for(lambda: all(bus.servo(i).torque_on for i in arm.ids), 5.0, "torque back on")
    # torque came on where the hand left the arm: no jump
    assert abs(bus.servo(12).read_register("Goal Position") - (2048 - 341)) <= 1


@pytest.fixture(scope="module")
def fast_arm(request, catalog):
    """A desk arm streaming at 500 Hz; ``goals[id]`` collects every Goal Position the sim
    receives (through the sim's log sink: append-only, so no log window can be missed)."""
    from armik.hardware.config import load_hardware

    from .conftest import HW
    cfg = fast(load_hardware(HW / "desk_arm.toml", catalog))
    goals: dict[int, list[int]] = {s.id: [] for s in cfg.servos}

    def sink(e):
        if e.address == GOAL and e.name in ("SYNC_WRITE", "WRITE"):
            goals[e.servo_id].append(e.value)

    bus = sim_for(cfg, log_sink=sink)
    # lost_after=50: the stream's loss detection is tested elsewhere (test_unplug_mid_stream);
    # here a host stall that starves the sim's pty thread must not end the stream
    with bus.serve_pty() as port, Arm(cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=50) as stream:
        yield goals, arm, stream


poses = st.lists(st.lists(st.floats(-4.0, 4.0, allow_nan=False), min_size=5, max_size=5),
                 min_size=3, max_size=12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=poses)
def test_every_goal_received_is_inside_limits_and_step_bounded(fast_arm, seq):
    goals, arm, stream = fast_arm
    n0 = {sid: max(len(g) - 1, 0) for sid, g in goals.items()}  # include the previous goal
    for pose in seq:
        c = stream.stats().cycles
        stream.command(np.array(pose))
        wait_for(lambda c=c: stream.stats().cycles >= c + 2, 10.0, "two cycles")
    assert stream.state is StreamState.RUNNING, stream.message
    # The stream counts a cycle once its read is answered or has timed out; on a loaded host the
    # sim's pty thread (this process, sharing its GIL) can be starved past the SDK's ~34 ms wait,
    # and the last cycles' goals are then still in the pty when the stream has counted them.
    # Count what the sim itself has taken, once it has caught up.
    wait_for(lambda: all(len(g) - n0[sid] >= 2 * len(seq) for sid, g in goals.items()), 10.0,
             f"the sim to take {2 * len(seq)} goals per servo ({stream.stats()})")
    for k, sid in enumerate(arm.ids):
        g = np.array(goals[sid][n0[sid]:])
        assert len(g) >= 2 * len(seq)
        assert np.all(g >= arm.gate.lower[k]) and np.all(g <= arm.gate.upper[k])
        # per cycle at most max_velocity * period (both in ticks)
        assert np.all(np.abs(np.diff(g)) <= arm.gate.max_step[k])


def test_corrupted_packet_is_retried_and_reported(desk):
    bus, _arm, stream, _link = desk
    seen = []

    def reported():
        m = stream.message  # read once: a later message may replace it at any cycle
        if m.startswith("corrupted status packet from servo 12 (joint2) (streaming present "
                        "positions) on ") and m.endswith("(retrying)"):
            seen.append(m)
        return bool(seen)

    # one corrupt status per try: when host load makes servo 11's reply time out first, the
    # SDK abandons the sync read before it parses servo 12's status, and that try is spent
    for _ in range(15):
        bus.inject(12, CorruptCrc(1))
        try:
            wait_for(reported, 1.0, "the corrupt packet to be reported", at_least=0)
            break
        except AssertionError:
            continue
    assert seen, stream.message
    assert stream.stats().corrupt >= 1
    c = stream.stats().cycles
    wait_for(lambda: stream.stats().cycles > c + 5, 5.0, "more cycles")
    assert stream.state is StreamState.RUNNING


def test_overload_stops_and_makes_the_others_safe(desk):
    bus, arm, stream, link = desk
    link.send(np.zeros(5))
    bus.inject(13, HardwareFault(0x20))
    wait_for(lambda: stream.state is StreamState.STOPPED, 5.0, "the stream to stop")
    assert stream.message == (
        "servo 13 (joint3) reports a hardware error: overload (Hardware Error Status 0x20); it "
        "switched its torque off; remove the cause (load, heat, supply), then power-cycle or "
        "reboot it; streaming stopped, torque is off on the other servos")
    assert not any(bus.servo(i).torque_on for i in arm.ids)
    assert link.status().message == stream.message and not link.status().connected


def test_unplug_mid_stream(desk):
    bus, arm, stream, link = desk
    bus.unplug(14)
    wait_for(lambda: stream.state is StreamState.STOPPED, 5.0, "the stream to stop")
    assert stream.message.startswith(
        "servo 14 (joint4) stopped answering (5 cycles in a row, each read retried once: servo 14 "
        "(joint4) did not answer (streaming present positions) on ")
    assert stream.message.endswith("; streaming stopped, torque is off on the other servos")
    assert not any(bus.servo(i).torque_on for i in arm.ids if i != 14)
    # present values of the lost servo are the last good ones, never zeros
    assert link.read()[3] == pytest.approx(0.0, abs=2e-3)
    assert stream.present_ticks()[3] != 0


def test_port_disappears_mid_stream(desk_cfg, catalog):
    bus = sim_for(desk_cfg)
    cm = bus.serve_pty()
    port = cm.__enter__()
    try:
        with Arm(desk_cfg, catalog, port=port, retries=5) as arm, Stream(arm) as stream:
            wait_for(lambda: stream.stats().cycles > 5, 5.0, "cycles")
            cm.__exit__(None, None, None)  # the adapter is gone
            wait_for(lambda: stream.state is StreamState.STOPPED, 5.0, "the stream to stop")
            assert stream.message.startswith(f"lost port {port} (")
            assert stream.message.endswith("was the adapter unplugged? plug it in and start "
                                           "again; the servos' Bus Watchdog stops them")
    finally:
        cm.__exit__(None, None, None)


def test_a_fired_watchdog_is_rearmed_and_goals_resume(desk):
    bus, arm, stream, link = desk
    bus.servo(12).write_register("Bus Watchdog", 255)  # as after a >300 ms host stall
    wait_for(lambda: stream.watchdog_trips >= 1, 5.0, "the trip to be noticed")
    assert stream.message == ("Bus Watchdog fired on servo(s) 12 (no packet for 300 ms: a host "
                              "or USB stall); re-armed, resuming with a soft start")
    assert bus.servo(12).read_register("Bus Watchdog") == 15  # 300 ms / 20 ms
    q = np.array([0.0, 0.2, 0.0, 0.0, 0.0])
    want = round(float(arm.tick_map.to_ticks(q)[1]))

    def reached():
        link.send(q)
        return bus.servo(12).read_register("Goal Position") == want

    # generous: on a loaded host the in-process sim's own stalls can trip the watchdog again
    # (seen: twice more, on every servo), and each re-arm starts the soft start over
    wait_for(reached, 30.0, "goals to reach the re-armed servo")
    assert stream.state is StreamState.RUNNING


def test_fast_sync_read_stream_follows_and_still_names_a_lost_servo(desk_cfg, catalog, serve):
    bus = sim_for(desk_cfg)
    port = serve(bus)
    with Arm(desk_cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=5, fast_read=True) as stream:
        q = np.array([0.1, 0.1, 0.1, 0.1, 0.0])
        expected = np.round(arm.tick_map.to_ticks(q)).astype(int)

        def follows():
            stream.command(q)
            p = stream.present_ticks()
            return p is not None and np.all(np.abs(p - expected) <= 1)

        wait_for(follows, 10.0, "the present pose to follow")
        assert any(e.name == "FAST_SYNC_READ" for e in list(bus.log)[-50:])
        bus.unplug(13)
        wait_for(lambda: stream.state is StreamState.STOPPED, 10.0, "the stream to stop")
        assert stream.message.startswith("servo 13 (joint3) stopped answering (5 cycles")


def test_present_velocity_in_joint_units(planar_cfg, catalog, serve):
    # Profile Velocity 5 (x 0.229 rpm = 78 ticks/s) from the file: the servos move far slower
    # than the soft start's 3 ticks a cycle (300 ticks/s at 100 Hz, still 78 at a loaded 26 Hz),
    # so the goal runs ahead and every servo cruises at its Profile Velocity. (At 20, 313
    # ticks/s, a servo caught up with each goal and stood still between cycles whenever the loop
    # ran below ~60 Hz: on a loaded host most samples were zeros.) A 1 s Bus Watchdog (planar3
    # has 100 ms): on a loaded host a 100 ms stall fired it, and its re-arm (goal = where the
    # servo stopped) broke the move being sampled.
    cfg = dataclasses.replace(planar_cfg, bus=dataclasses.replace(planar_cfg.bus,
                                                                  watchdog_ms=1000),
                              servos=tuple(
        dataclasses.replace(s, profile_velocity=5, direction=-1 if s.id == 2 else 1)
        for s in planar_cfg.servos))
    bus = sim_for(cfg)
    port = serve(bus)
    target = np.array([1.0, 1.0, -1.0])  # 652 ticks away: an 8 s move at 78 ticks/s
    with Arm(cfg, catalog, port=port, retries=5) as arm, Stream(arm, lost_after=5) as stream:
        assert bus.servo(1).read_register("Profile Velocity") == 5

        def goal_ahead() -> bool:  # the sim's own state: every goal 20+ ticks past its servo
            stream.command(target)
            return all(abs(s.read_register("Goal Position") - s.read_register("Present Position"))
                       >= 20 for s in bus.servos)

        wait_for(goal_ahead, 30.0, "the goals to run ahead of the servos")
        samples = []
        for _ in range(30):  # ~0.3 s of a move that has more than 0.25 s left at any loop rate
            stream.command(target)
            samples.append(stream.present_velocity())
            time.sleep(0.01)
        state, message = stream.state, stream.message
    assert state is StreamState.RUNNING, message
    v = np.median(np.array(samples), axis=0)
    w = 5 * 0.229 * 2 * np.pi / 60
    # joint 2 has direction -1: its servo turns backwards, the joint still moves positive
    assert v == pytest.approx([w, w, -w], rel=0.1)


def test_a_late_reply_is_survived(desk):
    from sim import LateReplies

    bus, _arm, stream, link = desk
    bus.inject(12, LateReplies(0.06, count=2))  # later than the SDK's ~34 ms wait, twice
    wait_for(lambda: stream.stats().timeouts >= 1, 5.0, "the late reply to time out")
    c = stream.stats().cycles
    wait_for(lambda: stream.stats().cycles > c + 20, 5.0, "the stream to carry on")
    assert stream.state is StreamState.RUNNING
    q = link.read()
    assert q is not None and np.all(np.isfinite(q))


def test_arm_over_the_sims_in_process_port(planar_cfg, catalog):
    bus = sim_for(planar_cfg)
    handler = bus.in_process_port()
    with Arm(planar_cfg, catalog, port="sim://in-process", handler=handler) as arm:
        assert arm.read_positions().tolist() == [2048, 2048, 2048]
        prev = arm.enable()
        sent = arm.send_ticks(np.array([3000.0, 2048.0, 1000.0]), prev)
        assert sent.tolist() == [2048 + 13, 2048, 2048 - 13]  # 120 deg/s at 100 Hz: 13 ticks
        assert bus.servo(1).read_register("Goal Position") == 2061
    assert not bus.servo(1).torque_on

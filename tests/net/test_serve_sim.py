"""``armik serve`` and its clients as separate processes on the loopback interface, against a
sim/ bus: remote mirror, remote replay, a client killed mid-stream, two clients, read-only, the
exposure rule, and bad payloads that must never move the arm nor crash the server.

Timing is load-robust: every wait polls a condition with a generous deadline; the only bounds on
elapsed time are lower bounds the server guarantees by construction."""

from __future__ import annotations

import math
import os
import signal
import threading
import time

import numpy as np
import pytest

from armik.net import wire
from armik.net.client import RemoteArm

from .conftest import Proc, free_port, running, served, sim_for, wait_for

pytestmark = pytest.mark.timeout(240)
IDS = (1, 2, 3)


def tick(deg: float) -> int:
    """planar3's XL430 (4096 ticks a turn, zero at 2048, direction +1)."""
    return round(2048 + deg * 4096 / 360)


def goals(bus) -> list[int]:
    return [bus.servo(i).read_register("Goal Position") for i in IDS]


def goal_history(bus, sid: int) -> list[int]:
    """Every Goal Position the sim took for servo ``sid``, oldest first."""
    return [e.value for e in list(bus.log) if e.servo_id == sid and e.address == 116
            and e.name in ("SYNC_WRITE", "WRITE")]


def torque(bus) -> list[bool]:
    return [bus.servo(i).torque_on for i in IDS]


def near(values, expected, tol=1) -> bool:
    return all(abs(a - b) <= tol for a, b in zip(values, expected))


def test_remote_mirror_drives_the_served_arm_and_leaves_it_limp(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (srv, ep):
        assert not any(torque(bus))  # serving starts with torque off
        target = [tick(10), tick(-20), tick(30)]
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "10,-20,30") as m:
            wait_for(lambda: near(goals(bus), target) or m.p.poll() is not None, 90,
                     "the pose to reach the servos")
            assert m.p.poll() is None, m.text()
            assert all(torque(bus))
            m.p.send_signal(signal.SIGINT)
            assert m.wait(60) == 130, m.text()
        assert "armik: interrupted" in m.err[-1]
        wait_for(lambda: not any(torque(bus)), 30, "torque off after the client left")
        assert srv.p.poll() is None, srv.text()


def test_remote_replay_plays_the_clip_through_the_server(planar_cfg, serve, clip_file):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (_, ep):
        seen: list[int] = []
        done = threading.Event()

        def watch() -> None:
            while not done.is_set():
                seen.append(bus.servo(2).read_register("Goal Position"))
                time.sleep(0.005)

        w = threading.Thread(target=watch)
        w.start()
        try:
            r = Proc("replay", str(clip_file), "--hardware", "planar3", "--remote", ep)
            rc = r.wait(180)
        finally:
            done.set()
            w.join()
        assert rc == 0, r.text()
        assert any(line.startswith(f"replayed {clip_file} (3.00 s planned") for line in r.out), \
            r.text()
        # j2 went past the last key (-10 deg) towards the middle one (-30 deg; how close it got
        # to -30 depends on how starved the stream was: its gate trims late cycles, and beside
        # another suite and two CPU hogs it turned at -12 deg), and the server reported the end
        # only once the last key was the servos' goal
        assert min(seen) <= tick(-11), min(seen)
        # and back to the last key: it became each servo's goal (the register itself may then
        # hold where the arm stands: torque off and the lease let go while a loaded host's
        # servo still trails its goal by a few ticks)
        for sid, extreme, last in ((1, max, tick(10)), (2, min, tick(-10)), (3, max, tick(20))):
            h = goal_history(bus, sid)
            after = h[h.index(extreme(h)):]
            assert any(abs(v - last) <= 1 for v in after), (sid, after[-5:])
        wait_for(lambda: not any(torque(bus)), 30, "torque off after the replay")


def test_a_remote_replay_hands_its_plan_to_the_view_before_sending(clip_file, monkeypatch):
    """As a local replay: the view times the clip's props by the plan (`replay --remote --view`
    of desk_arm_pick_place used to leave the block where it stood). The served arm is a
    stand-in recording the order of calls: the plan is handed over before the upload."""
    import io

    from armik.cli.replay import play, prepare
    from armik.net import remote_replay

    calls: list[str] = []

    class Served:  # what play_remote uses of RemoteArm
        joints = ("j1", "j2", "j3")
        period = 0.01
        leased = False
        endpoint = "tcp/127.0.0.1:1"

        def __init__(self, *a, **kw) -> None:
            self.traj = 0

        def open(self): return self
        def close(self, torque_off=True): calls.append("close")
        def take_lease(self): return ""
        def wait_present(self): return np.zeros(3)
        def control(self, what, **kw): return {"ok": True}
        def wait_torque(self, on, timeout_s): return None
        def state_age(self): return 0.0

        def upload(self, traj_id, times, q):
            calls.append("upload")
            self.traj = traj_id
            return float(times[-1])

        def state(self):
            return wire.State(seq=1, t_ns=0, flags=0, stream="running", traj_id=self.traj,
                              traj_state=wire.TRAJ_DONE, holder="", rate_hz=100.0,
                              latency_ms=1.0, q=np.zeros(3))

    monkeypatch.setattr(remote_replay, "RemoteArm", Served)
    plans: list[object] = []
    rec = play(prepare(clip_file, "planar3"), remote="tcp/127.0.0.1:1",
               on_plan=lambda p: (plans.append(p), calls.append("plan")), status=io.StringIO())
    assert calls == ["plan", "upload", "close"]
    assert len(plans) == 1 and plans[0] is rec.plan
    assert "clip" in [s.label for s in rec.plan.segments]


def test_a_client_killed_mid_stream_makes_the_arm_hold_then_torque_off(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--deadline", "0.5", "--watchdog", "2") as (srv, ep):
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "90,0,0") as m:
            wait_for(lambda: all(torque(bus)) or m.p.poll() is not None, 90, "torque on")
            wait_for(lambda: bus.servo(1).read_register("Present Position") > tick(5)
                     or m.p.poll() is not None, 90, "motion")
            assert m.p.poll() is None, m.text()
            m.p.kill()
            at_kill = bus.servo(1).read_register("Present Position")
            m.p.wait(timeout=10)
        srv.wait_line(lambda s: "silent for more than 0.5 s: holding the pose" in s, 60,
                      "the hold")
        t_hold = time.monotonic()
        at_hold = bus.servo(1).read_register("Present Position")
        assert all(torque(bus)), "torque went off before the watchdog time"
        assert at_hold < tick(90) - 20  # killed on the way
        wait_for(lambda: not any(torque(bus)), 60, "torque off after the watchdog")
        assert time.monotonic() - t_hold > 1.0  # off only after --watchdog (2 s) of holding
        # held where it stood: the goal is the present pose of the hold, not the client's 90 deg.
        # The servo moved up from the kill to the hold, and the test read ``at_hold`` after the
        # server's line (on a loaded host the servo was then still braking past the hold: 13
        # ticks beside two hogs), so the hold lies between the two readings; then it settles.
        held = goals(bus)[0]
        assert at_kill - 10 <= held <= at_hold + 10, (at_kill, held, at_hold)
        assert held < tick(90) - 20
        assert abs(bus.servo(1).read_register("Present Position") - held) <= 10
        assert srv.p.poll() is None, srv.text()


def test_two_clients_one_commands_and_the_others_goals_are_refused(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (srv, ep):
        target = [tick(10), tick(20), tick(30)]
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "10,20,30") as a:
            wait_for(lambda: near(goals(bus), target) or a.p.poll() is not None, 90, "A's pose")
            with running("mirror", "--remote", ep, "--no-view",
                         "--pose-deg=-10,-20,-30") as b:
                b.wait_line(lambda s: "observing: client" in s and "commands the arm" in s, 60,
                            "B observing")
                with RemoteArm(ep) as c:  # a third client that sends goals anyway
                    why = c.take_lease()
                    assert "commands the arm; observing" in why
                    for _ in range(50):
                        c.send(np.radians([-40.0, -40.0, -40.0]))
                        time.sleep(0.01)
                    srv.wait_line(lambda s: " refused " in s and "refused 0 " not in s, 30,
                                  "refused goals counted")
                assert near(goals(bus), target), goals(bus)
                assert b.p.poll() is None and a.p.poll() is None
            assert near(goals(bus), target)


def test_read_only_serves_state_and_refuses_every_goal(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--read-only") as (srv, ep), RemoteArm(ep) as c:
        assert c.info["read_only"] is True
        assert "read-only" in c.take_lease()
        np.testing.assert_allclose(c.wait_present(30), 0.0, atol=1e-3)
        for _ in range(30):
            c.send(np.radians([20.0, 20.0, 20.0]))
            time.sleep(0.01)
        assert not c.control("torque", on=True)["ok"]
        srv.wait_line(lambda s: "refused 30 " in s, 30, "30 refused goals")
        assert (not any(torque(bus)) and goals(bus) == [0, 0, 0]) or near(goals(bus), [2048] * 3)


def test_listening_beyond_localhost_is_refused_in_one_line():
    r = Proc("serve", "--hardware", "planar3", "--listen", f"tcp/0.0.0.0:{free_port()}")
    assert r.wait(60) == 2
    assert len(r.err) == 1 and r.err[0].startswith(
        "armik: error: --listen: refusing to listen on tcp/0.0.0.0:"), r.text()
    assert r.out == []  # nothing started: no sim, no session


def test_a_port_in_use_fails_before_the_servos_are_touched(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (_, ep):
        r = Proc("serve", "--hardware", "planar3", "--port", "/nonexistent", "--listen", ep)
        assert r.wait(60) == 2
        assert r.err[-1].startswith("armik: error: cannot open the Zenoh session"), r.text()


def _flood(session, prefix: str, client: str, rng: np.random.Generator) -> int:
    """Every kind of bad payload to every armik key; returns how many were sent."""
    n = 0
    bad = [rng.bytes(int(k)) for k in rng.integers(0, 200, 40)]
    bad += [wire.encode_goal(client, 1, np.array([0.3, math.nan, 0.3])),
            wire.encode_goal(client, 2, np.array([math.inf, 0.0, 0.0])),
            wire.encode_goal(client, 3, np.full(4, 0.3)),  # one joint too many
            wire.encode_goal(client, 4, np.zeros(60_000)),  # 480 kB, a count that is a lie
            wire.encode_goal(client, 4, np.zeros(3)) + bytes(8_000_000),  # 8 MB
            wire.encode_goal(client, 5, np.full(3, 0.5))[:-1]]  # cut short
    for payload in bad:
        session.put(f"{prefix}/goal", payload)
        session.put(f"{prefix}/alive", payload)
        n += 2
    trajs = [b"", b"AKT1" + bytes(16) + b"\xff" * 10,
             wire.encode_trajectory(client, 1, np.array([0.0, 0.5]),
                                    np.array([[0.3, 0.3, math.nan], [0.3, 0.3, 0.3]])),
             wire.encode_trajectory(client, 2, np.array([0.0, 1e6]), np.full((2, 3), 0.3))]
    controls = [b"{", b"[]" * 3000, b'{"op": "torque", "client": "xx"}', b"\x00" * 5000,
                b'{"op": "frobnicate", "client": "' + client.encode() + b'"}',
                b'{"op": "torque", "on": "yes", "client": "' + client.encode() + b'"}']
    for key, payloads in (("trajectory", trajs), ("control", controls)):
        for payload in payloads:
            for _ in session.get(f"{prefix}/{key}", payload=payload, timeout=5.0):
                pass
            n += 1
    return n


def _ros_flood(session, gid: bytes) -> int:
    from armik.net import ros

    from .cdr import encode_joint_state

    key = ros.topic_key(0, "/joint_command", ros.JOINT_STATE)
    att = ros.attachment(1, time.time_ns(), gid)
    payloads = [encode_joint_state(["j1"], [math.nan]), encode_joint_state(["elbow"], [0.4]),
                encode_joint_state(["j1", "j9"], [0.4, 0.4]),
                encode_joint_state([f"j{k}" for k in range(1000)], [0.4] * 1000),
                b"\x00\x01\x00\x00" + b"\xff" * 50, os.urandom(100)]
    for p in payloads:
        session.put(key, p, attachment=att)
    session.put(key, encode_joint_state(["j1"], [0.4]))  # no attachment: not rmw_zenoh's
    return len(payloads) + 1


def test_bad_payloads_never_move_the_arm_and_never_crash_the_server(planar_cfg, serve):
    from .conftest import zenoh_session

    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (srv, ep), RemoteArm(ep) as c:
        assert c.take_lease() == ""
        c.wait_present(30)
        c.send(np.zeros(3))
        assert c.control("torque", on=True)["ok"]
        wait_for(lambda: all(torque(bus)), 60, "torque on")
        wait_for(lambda: near(goals(bus), [2048] * 3, 0), 60, "the zero goal")
        rng = np.random.default_rng(16)
        s = zenoh_session(ep)
        try:
            sent = _flood(s, c.prefix, c.client, rng)
            sent += _ros_flood(s, bytes.fromhex(c.client))
            seq0 = c.state().seq
            wait_for(lambda: c.state().seq > seq0 + 20, 60, "state still published")
        finally:
            s.close()
        assert sent > 100
        line = srv.wait_line(lambda s: " bad " in s and " bad 0 " not in s, 30, "bad counted")
        assert all(torque(bus)) and goals(bus) == [2048] * 3, (goals(bus), line)
        assert srv.p.poll() is None and not any("Traceback" in e for e in srv.err), srv.text()
        c.send(np.radians([5.0, 0.0, 0.0]))  # the server still takes a good goal
        wait_for(lambda: goals(bus)[0] == tick(5), 60, "a good goal after the flood")


def test_a_stalled_client_is_held_then_takes_the_arm_again(planar_cfg, serve):
    """SIGSTOP the client past the deadline: the server holds the arm; SIGCONT: the client's
    next lease check takes it again and the move goes on (torque stayed on: --watchdog 60)."""
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--deadline", "0.5", "--watchdog", "60") as (srv, ep):
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "90,0,0") as m:
            wait_for(lambda: bus.servo(1).read_register("Present Position") > tick(5)
                     or m.p.poll() is not None, 90, "motion")
            m.p.send_signal(signal.SIGSTOP)
            try:
                srv.wait_line(lambda s: "silent for more than 0.5 s: holding the pose" in s, 60,
                              "the hold")
                held = goals(bus)[0]
                assert held < tick(85)
            finally:
                m.p.send_signal(signal.SIGCONT)
            wait_for(lambda: goals(bus)[0] == tick(90) or m.p.poll() is not None, 90,
                     "the move to go on")
            assert all(torque(bus)) and m.p.poll() is None, m.text()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stopping_the_server_turns_torque_off(planar_cfg, serve, sig):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (srv, ep), RemoteArm(ep) as c:
        assert c.take_lease() == ""
        c.wait_present(30)
        c.send(np.radians([10.0, 0.0, 0.0]))
        assert c.control("torque", on=True)["ok"]
        wait_for(lambda: all(torque(bus)), 60, "torque on")
        srv.p.send_signal(sig)
        assert srv.wait(60) == 130, srv.text()
        assert srv.err[-1] == "armik: interrupted"
        assert not any(torque(bus))


def test_hold_keeps_torque_through_silence_and_exit(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--hold", "--deadline", "0.5", "--watchdog", "0.5") as (srv, ep):
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "20,0,0") as m:
            wait_for(lambda: goals(bus)[0] == tick(20) or m.p.poll() is not None, 90, "pose")
            m.p.kill()
            m.p.wait(timeout=10)
        srv.wait_line(lambda s: "holding the pose (--hold: torque stays on)" in s, 60, "hold")
        t0 = time.monotonic()
        # the watchdog (0.5 s) would have fired by now without --hold; counted in the server's
        # own status lines (one a second), not in wall-clock margins
        n = len(srv.out)
        wait_for(lambda: len(srv.out) >= n + 2, 60, "two more status lines")
        assert time.monotonic() - t0 > 0.5 and all(torque(bus)), srv.text()
        srv.p.send_signal(signal.SIGINT)
        assert srv.wait(60) == 130
        assert all(torque(bus))  # --hold: torque stays on at exit


def test_a_client_whose_server_dies_says_so_in_one_line(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (srv, ep):
        with running("mirror", "--remote", ep, "--no-view", "--pose-deg", "10,0,0") as m:
            wait_for(lambda: goals(bus)[0] == tick(10) or m.p.poll() is not None, 90, "pose")
            srv.p.kill()  # the server's Bus Watchdog (100 ms) stops the servos by itself
            srv.p.wait(timeout=10)
            assert m.wait(60) == 2, m.text()
        assert m.err[-1].startswith(f"armik: error: the armik server at {ep} has been silent "
                                    "for"), m.text()
        wd = [bus.servo(i).read_register("Bus Watchdog") for i in IDS]
        assert all(w in (-1, 255) for w in wd), wd  # fired on every servo

"""``armik teleop`` with the follower (or the leader) served by ``armik serve`` in another
process, on the loopback interface, against sim/ buses served on ptys by this process: the
follower follows through its server's safety gate (a leader pose past the served follower's
limits is clamped there, whatever the teleop side's file says), --record works, a teleop killed
mid-stream leaves the follower held and then limp, and a served leader must be read-only.

Timing is load-robust: every wait polls a condition with a generous deadline."""

from __future__ import annotations

import math
import signal
from pathlib import Path

import numpy as np
import pytest

from armik.hardware.config import load_hardware
from armik.model.clipfile import load_clip
from sim import MoveByHand

from .conftest import HW, Proc, running, served, sim_for, wait_for

pytestmark = pytest.mark.timeout(240)
GOAL = 116  # Goal Position's address on the XL330 / XL430
TICKS_PER_DEG = 4096 / 360
PAN_MAX_DEG = 10.0  # the served follower's shoulder_pan limit (the shipped file: 150)


def served_follower(tmp_path: Path, **pan: str) -> Path:
    """koch_follower.toml with shoulder_pan's ``key = value`` lines replaced by ``pan``: the
    file the server uses (the teleop side keeps the shipped one)."""
    text = (HW / "koch_follower.toml").read_text(encoding="utf-8")
    head, sep, tail = text.partition('joint = "shoulder_pan"')
    block, rest = tail.split("\n\n", 1)
    lines = [f"{line.split(' = ')[0]} = {pan[line.split(' = ')[0]]}"
             if line.split(" = ")[0] in pan else line for line in block.splitlines()]
    out = tmp_path / "bench_follower.toml"
    out.write_text(head + sep + "\n".join(lines) + "\n\n" + rest, encoding="utf-8")
    assert all(f"{k} = {v}\n" in out.read_text() for k, v in pan.items())
    return out


def goal(bus, servo: int) -> int:
    return bus.servo(servo).read_register("Goal Position")


def teleop_args(lport: str, ep: str, *extra: str) -> tuple[str, ...]:
    return ("teleop", "--leader", "koch_leader", "--follower", "koch_follower",
            "--leader-port", lport, "--follower-remote", ep, "--no-view", "--retries", "20",
            *extra)


def test_a_served_follower_follows_within_its_servers_limits_and_records(catalog, serve,
                                                                          tmp_path):
    served_file = served_follower(tmp_path, min_deg=f"{-PAN_MAX_DEG}", max_deg=f"{PAN_MAX_DEG}")
    lbus = sim_for(load_hardware(HW / "koch_leader.toml", catalog))
    fbus = sim_for(load_hardware(served_file, catalog))
    lport, fport = serve(lbus), serve(fbus)
    clip = tmp_path / "take.toml"
    pan_max = 2048 + math.floor(PAN_MAX_DEG * TICKS_PER_DEG)  # the last tick inside the limit
    with served(fport, hardware=str(served_file)) as (srv, ep):
        with running(*teleop_args(lport, ep, "--record", str(clip))) as t:
            wait_for(lambda: all(s.torque_on for s in fbus.servos) or t.p.poll() is not None,
                     60, "the served follower's torque to go on")
            assert t.p.poll() is None, t.text()
            # by hand: shoulder_pan +300 ticks (26 deg, past the served 10 deg), elbow +400
            lbus.inject(1, MoveByHand(300))
            lbus.inject(3, MoveByHand(400))
            wait_for(lambda: (goal(fbus, 1) == pan_max and goal(fbus, 3) == 2048 + 400)
                     or t.p.poll() is not None, 60, "the follower to follow, clamped")
            assert t.p.poll() is None, t.text()
            wait_for(lambda: abs(fbus.servo(1).read_register("Present Position") - pan_max)
                     <= 1 and abs(fbus.servo(3).read_register("Present Position") - 2448) <= 1,
                     60, "the follower to get there")
            # the server's gate clamped every pan goal to its file's 10 deg: never beyond
            pans = [e.value for e in fbus.log_entries() if e.servo_id == 1 and e.address == GOAL]
            assert max(pans) == pan_max, max(pans)
            # the leader is never driven: torque off, no goal ever written to it
            assert not any(s.torque_on for s in lbus.servos)
            assert not [e for e in lbus.log_entries() if e.address == GOAL]
            t.p.send_signal(signal.SIGINT)
            assert t.wait(60) == 0, t.text()
        assert any("keys in" in line for line in t.err), t.text()
        wait_for(lambda: not any(s.torque_on for s in fbus.servos), 30,
                 "torque off when teleop leaves")
        # the clip ends where the served follower stood (the clamped pan, the elbow)
        last = np.asarray(load_clip(clip).keys[-1].q)
        assert last[0] == pytest.approx(math.radians(PAN_MAX_DEG), abs=math.radians(1.0))
        assert last[2] == pytest.approx(math.radians(400 / TICKS_PER_DEG), abs=math.radians(1.0))
        # this server takes goals: as a leader it is refused, in one line, before anything moves
        r = Proc("teleop", "--follower", "koch_follower", "--follower-port", fport,
                 "--leader-remote", ep, "--no-view")
        assert r.wait(60) == 2, r.text()
        assert r.err[-1].startswith("armik: error: --leader-remote: the leader served at "
                                    f"{ep} accepts goals and torque requests"), r.text()
        assert "--read-only" in r.err[-1] and not any("Traceback" in e for e in r.err)
        assert srv.p.poll() is None, srv.text()


def test_a_teleop_killed_mid_stream_leaves_the_served_follower_held_then_limp(catalog, serve,
                                                                              tmp_path):
    served_file = served_follower(tmp_path, max_velocity_deg_s="30.0")  # a slow pan
    lbus = sim_for(load_hardware(HW / "koch_leader.toml", catalog))
    fbus = sim_for(load_hardware(served_file, catalog))
    lport, fport = serve(lbus), serve(fbus)
    with served(fport, "--deadline", "0.5", "--watchdog", "2", hardware=str(served_file)) \
            as (srv, ep):
        with running(*teleop_args(lport, ep)) as t:
            wait_for(lambda: all(s.torque_on for s in fbus.servos) or t.p.poll() is not None,
                     60, "torque on")
            lbus.inject(1, MoveByHand(1000))  # 88 deg: about 2.9 s at the served 30 deg/s
            wait_for(lambda: fbus.servo(1).read_register("Present Position") > 2048 + 20
                     or t.p.poll() is not None, 60, "the follower to start moving")
            assert t.p.poll() is None, t.text()
            t.p.kill()
            t.p.wait(timeout=10)
        srv.wait_line(lambda s: "silent for more than 0.5 s: holding the pose" in s, 60,
                      "the hold")
        at_hold = fbus.servo(1).read_register("Present Position")
        assert all(s.torque_on for s in fbus.servos), "torque went off before the watchdog"
        assert at_hold < 2048 + 1000 - 100  # killed on the way
        wait_for(lambda: not any(s.torque_on for s in fbus.servos), 60,
                 "torque off after the watchdog")
        srv.wait_line(lambda s: "no commanding client" in s and "torque off" in s, 30,
                      "the watchdog's torque off")
        # held where it stood, not where the leader went
        assert abs(goal(fbus, 1) - at_hold) <= 12, (goal(fbus, 1), at_hold)
        assert srv.p.poll() is None, srv.text()


def test_a_read_only_served_leader_drives_a_served_follower(catalog, serve):
    """Both arms served (teleop on a third computer): the leader read-only, never driven."""
    lbus = sim_for(load_hardware(HW / "koch_leader.toml", catalog))
    fbus = sim_for(load_hardware(HW / "koch_follower.toml", catalog))
    lport, fport = serve(lbus), serve(fbus)
    with served(lport, "--read-only", hardware="koch_leader") as (lsrv, lep), \
            served(fport, hardware="koch_follower") as (fsrv, fep):
        with running("teleop", "--follower", "koch_follower", "--leader-remote", lep,
                     "--follower-remote", fep, "--no-view") as t:
            wait_for(lambda: all(s.torque_on for s in fbus.servos) or t.p.poll() is not None,
                     60, "the follower's torque to go on")
            lbus.inject(2, MoveByHand(-250))
            wait_for(lambda: goal(fbus, 2) == 2048 - 250 or t.p.poll() is not None, 60,
                     "the follower to follow the served leader")
            assert t.p.poll() is None, t.text()
            t.p.send_signal(signal.SIGINT)
            assert t.wait(60) == 130, t.text()
        wait_for(lambda: not any(s.torque_on for s in fbus.servos), 30, "torque off")
        assert not any(s.torque_on for s in lbus.servos)
        assert not [e for e in lbus.log_entries() if e.address == GOAL]
        assert lsrv.p.poll() is None and fsrv.p.poll() is None, lsrv.text() + fsrv.text()


@pytest.mark.parametrize(("extra", "message"), [
    (("--follower-remote", "tcp/127.0.0.1:7447", "--follower-port", "/dev/ttyACM0"),
     "--follower-port: the follower's port is its server's when --follower-remote is given"),
    (("--leader-remote-config", "laptop.json5"), "--leader-remote-config: needs --leader-remote"),
    (("--leader-remote", "tcp/127.0.0.1"), "--leader-remote: bad endpoint 'tcp/127.0.0.1'"),
])
def test_remote_options_are_checked_before_anything_opens(extra, message):
    r = Proc("teleop", "--follower", "koch_follower", "--no-view", *extra)
    assert r.wait(60) == 2, r.text()
    assert len(r.err) == 1 and r.err[0].startswith("armik: error: " + message), r.text()
    assert r.out == []  # no sim started, nothing connected

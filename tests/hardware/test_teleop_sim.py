"""``armik teleop`` between two simulated buses: the follower follows the leader through the
follower file's mapping and safety gate, the leader is never driven, Ctrl-C leaves the follower's
torque off, and the recorded clip replays."""

from __future__ import annotations

import math
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import tomllib

from armik.hardware.config import load_hardware
from armik.hardware.teleop import BoundMap, read_teleop_map
from armik.model.clipfile import load_clip
from sim import MoveByHand

from .conftest import HW, sim_for, wait_for
from .test_cli_sim import armik_running, run_armik

pytestmark = pytest.mark.timeout(120)
GOAL = 116
TICKS_PER_DEG = 4096 / 360


def follower_file(tmp_path: Path, elbow: str) -> Path:
    """koch_follower.toml with the elbow_flex [[teleop.joint]] entry replaced by ``elbow``."""
    text = (HW / "koch_follower.toml").read_text(encoding="utf-8")
    head, sep, rest = text.partition('[[teleop.joint]]\njoint = "elbow_flex"')
    assert sep, "the shipped file maps elbow_flex"
    _, _, tail = rest.partition("\n\n")
    out = tmp_path / "follower.toml"
    out.write_text(head + elbow + "\n\n" + tail, encoding="utf-8")
    return out


def test_shipped_follower_maps_every_joint_one_to_one(catalog):
    cfg = load_hardware(HW / "koch_follower.toml", catalog)
    teleop = read_teleop_map(cfg)
    assert teleop.leader == "koch_leader"
    assert [(m.joint, m.leader_joint, m.direction, m.scale, m.offset) for m in teleop.joints] \
        == [(s.joint, s.joint, 1, 1.0, 0.0) for s in cfg.servos]
    leader = load_hardware(HW / "koch_leader.toml", catalog)
    assert [s.model for s in leader.servos] == ["XL330-M077"] * 6
    assert [s.model for s in cfg.servos] == ["XL430-W250"] * 2 + ["XL330-M288"] * 4


def test_mapping_is_offset_plus_direction_times_scale(catalog, tmp_path):
    import armik

    path = follower_file(tmp_path, '[[teleop.joint]]\njoint = "elbow_flex"\n'
                         'leader_joint = "wrist_flex"\ndirection = -1\nscale = 0.5\n'
                         'offset_deg = 5.0')
    cfg = load_hardware(path, catalog)
    bound = read_teleop_map(cfg).bind(armik.load_model("koch"), path)
    assert isinstance(bound, BoundMap)
    q = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])  # the leader's model pose [rad]
    # elbow_flex (index 2) follows the leader's wrist_flex (index 3), the others one to one
    expected = q.copy()
    expected[2] = math.radians(5.0) - 0.5 * q[3]
    assert bound(q) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize(("entry", "message"), [
    ('joint = "elbw_flex"', "teleop.joint[2].joint: unknown joint 'elbw_flex' (did you mean "
     "'elbow_flex'"),
    ('joint = "elbow_flex"\nscale = 0.0', "teleop.joint[2].scale: scale 0 must be within "
     "(0, 100]"),
    ('joint = "elbow_flex"\ndirection = 0', "teleop.joint[2].direction: direction must be 1 or "
     "-1"),
    ('joint = "elbow_flex"\noffset_m = 0.01', "teleop.joint[2].offset_m: joint 'elbow_flex' is "
     "revolute: give offset_deg"),
    ('joint = "elbow_flex"\nleader_joint = "elbow"', "teleop.joint[2].leader_joint: unknown "
     "leader joint 'elbow'"),
    ('joint = "elbow_flex"\ngain = 2', "teleop.joint[2].gain: unknown key"),
])
def test_a_bad_mapping_is_one_line_and_exit_2(tmp_path, entry, message):
    path = follower_file(tmp_path, "[[teleop.joint]]\n" + entry)
    out = run_armik("teleop", "--follower", str(path), "--no-view", "--seconds", "1")
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert message in out.stderr, out.stderr


def test_no_leader_is_one_line_and_exit_2(tmp_path):
    text = (HW / "koch_follower.toml").read_text(encoding="utf-8")
    path = tmp_path / "f.toml"
    path.write_text(text.replace('leader = "koch_leader"', ""), encoding="utf-8")
    out = run_armik("teleop", "--follower", str(path), "--no-view")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "teleop.leader: no leader: pass --leader F1" in out.stderr


def test_follower_follows_the_leader_and_the_recording_replays(catalog, serve, tmp_path):
    leader_cfg = load_hardware(HW / "koch_leader.toml", catalog)
    follower_path = follower_file(
        tmp_path, '[[teleop.joint]]\njoint = "elbow_flex"\ndirection = -1\nscale = 0.5\n'
        'offset_deg = 5.0')
    follower_cfg = load_hardware(follower_path, catalog)
    lbus, fbus = sim_for(leader_cfg), sim_for(follower_cfg)
    lport, fport = serve(lbus), serve(fbus)
    clip = tmp_path / "take.toml"
    with armik_running("teleop", "--leader", "koch_leader", "--follower", str(follower_path),
                       "--leader-port", lport, "--follower-port", fport, "--no-view",
                       "--record", str(clip), "--retries", "20") as p:
        wait_for(lambda: all(s.torque_on for s in fbus.servos) or p.poll() is not None, 30,
                 "the follower's torque to go on")
        assert p.poll() is None, p.communicate()
        # the leader is moved by hand: shoulder_pan +300 ticks, elbow_flex +400 ticks
        lbus.inject(1, MoveByHand(300))
        lbus.inject(3, MoveByHand(400))
        elbow = round(2048 + 5.0 * TICKS_PER_DEG - 0.5 * 400)  # offset - 0.5 x leader
        wait_for(lambda: (fbus.servo(1).read_register("Goal Position") == 2048 + 300
                          and fbus.servo(3).read_register("Goal Position") == elbow)
                 or p.poll() is not None, 30, "the follower to follow")
        assert p.poll() is None, p.communicate()
        wait_for(lambda: abs(fbus.servo(1).read_register("Present Position") - 2348) <= 1
                 and abs(fbus.servo(3).read_register("Present Position") - elbow) <= 1, 30,
                 "the follower to get there")
        # the leader is never driven: torque off throughout, no goal ever written to it
        assert not any(s.torque_on for s in lbus.servos)
        assert not [e for e in lbus.log_entries() if e.address == GOAL]
        # every follower goal stayed inside the gate: one cycle's step at most
        steps = np.abs(np.diff([e.value for e in fbus.log_entries()
                                if e.servo_id == 1 and e.address == GOAL]))
        assert steps.max() <= math.ceil(120.0 * TICKS_PER_DEG / 100)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    assert not any(s.torque_on for s in fbus.servos)  # torque off on Ctrl-C (no --hold)
    assert "keys in" in err
    # the clip ends where the follower stood, and armik replay plays it back on the follower
    doc = load_clip(clip)
    assert [j.name for j in doc.joints][:6] == [s.joint for s in follower_cfg.servos]
    last = np.asarray(doc.keys[-1].q)
    assert last[0] == pytest.approx(math.radians(300 / TICKS_PER_DEG), abs=math.radians(1.0))
    assert last[2] == pytest.approx(math.radians((elbow - 2048) / TICKS_PER_DEG),
                                    abs=math.radians(1.0))
    fbus.servo(1).write_register("Torque Enable", 0)
    fbus.servo(1).move_by_hand(-300)  # somewhere else, so the replay has to move it back
    out = run_armik("replay", str(clip), "--hardware", str(follower_path), "--port", fport,
                    "--retries", "20", timeout=90)
    assert out.returncode == 0, out.stderr
    assert abs(fbus.servo(1).read_register("Goal Position") - (2048 + 300)) <= 12


def test_koch_files_are_marked_unverified():
    for name in ("koch_leader", "koch_follower"):
        text = (HW / f"{name}.toml").read_text(encoding="utf-8")
        assert "Unverified on hardware" in text
        assert tomllib.loads(text)["bus"]["model"] == "koch"


def test_teleop_help_lists_the_options():
    out = subprocess.run(["python3", "-m", "armik", "teleop", "--help"], capture_output=True,
                         text=True, timeout=30, cwd=Path(__file__).resolve().parents[2])
    assert out.returncode == 0
    for opt in ("--leader", "--follower", "--record", "--no-view", "--hold"):
        assert opt in out.stdout


class FakeFollower:
    """An ArmLink that records what it is asked."""

    def __init__(self) -> None:
        from armik.control.io import LinkStatus

        self.calls: list[str] = []
        self.pose = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
        self._status = LinkStatus(connected=True, torque_on=True, following=False,
                                  rate_hz=100.0, latency_ms=1.0)

    def send(self, q):
        self.calls.append("send")

    def read(self):
        return self.pose

    def status(self):
        return self._status

    def set_torque(self, on):
        self.calls.append(f"torque {on}")

    def emergency_stop(self):
        self.calls.append("stop")

    def set_follow(self, on):
        self.calls.append(f"follow {on}")


def test_the_view_shows_the_follower_and_the_leader_as_the_ghost():
    from armik.cli.teleop_view import TeleopExtension, TeleopLink
    from armik.viewer.camera import Camera
    from armik.viewer.extension import ViewerContext
    from armik.viewer.input import Action

    follower = FakeFollower()
    link = TeleopLink(follower)
    leader_q = np.array([-0.1, 0.0, 0.2, 0.0, 0.0, 0.3])
    ext = TeleopExtension(link, lambda: leader_q)
    ctx = ViewerContext(session=None, camera=Camera(), link=link)  # type: ignore[arg-type]
    link.send(np.zeros(6))  # the screen never commands the follower
    assert follower.calls == []
    assert link.status().following and link.read() is follower.pose  # the model: the follower
    ext.update(0.016, ctx)
    assert ctx.ghost_q is leader_q  # the ghost: the leader
    assert "teleop, follower torque on" in ext.hud_lines(ctx)[0]
    assert ext.on_action(Action.TOGGLE_FOLLOW, ctx) and follower.calls == []
    assert ext.on_action(Action.EMERGENCY_STOP, ctx) and follower.calls == ["stop"]


def test_teleop_step_sends_nothing_before_the_leader_is_read_and_never_a_nan():
    from armik.hardware.teleop import Teleop

    poses: list[np.ndarray | None] = [None, np.array([0.0, 1.0]), np.array([np.nan, 1.0])]
    sent: list[np.ndarray] = []
    recorded: list[float] = []

    class Source:
        def read(self):
            return poses.pop(0)

    bound = BoundMap(index=np.array([1, 0]), gain=np.array([2.0, -1.0]),
                     offset=np.array([0.5, 0.0]))
    t = Teleop(Source(), sent.append, bound, record=lambda t, q: recorded.append(t))
    assert t.step(0.0) is None and sent == []
    assert t.step(0.01) == pytest.approx([2.5, -0.0])
    assert t.step(0.02) is None  # a NaN from the leader is never sent
    assert len(sent) == 1 and recorded == [0.01] and t.sent == 1


def test_with_the_window_the_follower_still_follows_and_torque_goes_off(catalog, serve):
    leader_cfg = load_hardware(HW / "koch_leader.toml", catalog)
    follower_cfg = load_hardware(HW / "koch_follower.toml", catalog)
    lbus, fbus = sim_for(leader_cfg), sim_for(follower_cfg)
    lport, fport = serve(lbus), serve(fbus)
    env = {"SDL_VIDEODRIVER": "offscreen", "PYOPENGL_PLATFORM": "egl",
           "SDL_AUDIODRIVER": "dummy"}
    with armik_running("teleop", "--follower", "koch_follower", "--leader-port", lport,
                       "--follower-port", fport, "--max-frames", "100000", "--retries", "20",
                       **env) as p:
        wait_for(lambda: all(s.torque_on for s in fbus.servos) or p.poll() is not None, 60,
                 "the follower's torque to go on")
        assert p.poll() is None, p.communicate()
        lbus.inject(5, MoveByHand(-250))  # wrist_roll
        wait_for(lambda: fbus.servo(5).read_register("Goal Position") == 2048 - 250
                 or p.poll() is not None, 30, "the follower to follow")
        assert p.poll() is None, p.communicate()
        p.send_signal(signal.SIGTERM)
        p.communicate(timeout=30)
    assert p.returncode == 130
    assert not any(s.torque_on for s in fbus.servos)
    assert not any(s.torque_on for s in lbus.servos)


@pytest.mark.parametrize(("args", "message"), [
    (("--seconds", "-1"), "armik: error: --seconds: must be > 0, got -1\n"),
    (("--record", "take.csv"), "armik: error: --record: a clip is a .toml file, got take.csv\n"),
    (("--leader", "planar3"), "teleop.joint[0].leader_joint: unknown leader joint "
     "'shoulder_pan'; known leader joints: j1, j2, j3\n"),
])
def test_bad_arguments_are_one_line_and_exit_2(args, message):
    out = run_armik("teleop", "--follower", "koch_follower", "--no-view", *args)
    assert out.returncode == 2 and out.stderr.endswith(message), out.stderr
    assert out.stderr.count("\n") == 1

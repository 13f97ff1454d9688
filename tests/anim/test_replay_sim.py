"""``armik replay`` against the simulated bus over a pty: the goals the servos receive follow
the spline and stay inside the limits; a too-fast clip is refused before any byte is sent."""

from __future__ import annotations

import io
import math
import time

import numpy as np
import pytest

import sim
from armik import data
from armik.anim.clip import Keyframe
from armik.anim.spline import Interpolation
from armik.cli import main
from armik.cli.replay import play, prepare
from armik.errors import LimitViolation
from armik.model import load_model
from armik.model.clipfile import empty_clip, save_clip

HW = data.builtin_path("hardware", "planar3")
GOAL_POSITION = 116  # XL430-W250 control table address, 4 bytes
RAD_PER_TICK = 2 * math.pi / 4096
LIMIT_RAD = math.radians(150.0)  # planar3.toml min_deg / max_deg

pytestmark = pytest.mark.timeout(60)
# generous retries: the sim serves the pty from a thread sharing this process's GIL, which a
# loaded host can starve past the SDK's ~34 ms timeout (the retry logic is tested in
# tests/hardware, not here)
RETRIES = 5


def _bus():
    return sim.SimBus([sim.SimServo(i, "XL430-W250") for i in (1, 2, 3)], baud=1_000_000)


def _clip(tmp_path, keys, name="c.toml"):
    clip = empty_clip(load_model("planar3"), "test", Interpolation.MONOTONE)
    clip = type(clip)(clip.model, clip.joints, tuple(Keyframe.of(t, q) for t, q in keys),
                      clip.interpolation, "test")
    return save_clip(clip, tmp_path / name)


def _calm_hw(tmp_path):
    """planar3.toml with a 1 s Bus Watchdog: a test process that starves the sim's pty thread
    for 100 ms must not fire it (re-arming resets goals to the present pose, which is tested
    in tests/hardware); everything else -- IDs, limits, speeds -- is the shipped file."""
    text = HW.read_text()
    assert "watchdog_ms = 100" in text
    path = tmp_path / "planar3.toml"
    path.write_text(text.replace("watchdog_ms = 100", "watchdog_ms = 1000"))
    return str(path)


def _goals(bus):
    """(bus time, servo id, q [rad]) of every Goal Position the servos received."""
    out = []
    for e in bus.log:
        if e.instruction == sim.Instruction.SYNC_WRITE and e.address == GOAL_POSITION:
            out.append((e.time, e.servo_id, (e.value - 2048) * RAD_PER_TICK))
    return out


def test_goals_on_the_bus_follow_the_spline_within_limits(tmp_path):
    # peak speeds stay under a third of the 120 deg/s limit: on an idle host the safety gate
    # trims no step; a stream cycle starved for several periods on a loaded one still makes it
    # trim (the step allowed is the limit times the nominal period), see below
    keys = [(0.0, [0.3, -0.2, 0.1]), (0.8, [0.6, 0.1, -0.2]), (1.6, [0.2, 0.4, 0.0])]
    path = _clip(tmp_path, keys)
    bus = _bus()
    with bus.serve_pty() as port:
        rec = play(prepare(path, _calm_hw(tmp_path)), port=port, status=io.StringIO(),
                   retries=RETRIES)
        offset = time.monotonic() - bus.clock()  # bus time -> time.monotonic
    goals = _goals(bus)
    plan = rec.plan
    assert [s.label for s in plan.segments] == ["soft start", "clip"]
    # goals all through the plan for every servo (how many a second is the host's business: a
    # loaded one ran this stream at 30-60 Hz; the rate is measured in benchmarks/)
    for sid in (1, 2, 3):
        times = [t_bus for t_bus, s, _ in goals if s == sid]
        assert len(times) >= 20 and times[-1] - times[0] >= 0.9 * plan.duration
    # every command the replay sent is the plan (soft start, then the clip's spline) at its time
    for t_sent, q in rec.sent[::10]:
        np.testing.assert_allclose(q, plan.pose(min(t_sent - rec.t0, plan.duration)))
    clip_seg = plan.segments[1]
    t_key = clip_seg.start + 0.8
    np.testing.assert_allclose(plan.pose(t_key), keys[1][1], atol=1e-12)
    sent_t = np.array([t for t, _ in rec.sent])
    sent_q = np.array([q for _, q in rec.sent])
    checked = 0
    previous: dict[int, float] = {}
    # On a loaded host a stream cycle can stall past the Bus Watchdog; the hardware
    # stream then re-arms it (writes to Bus Watchdog) and restarts from the present pose.
    rearmed = np.array([e.time for e in bus.log if e.name == "WRITE" and e.address == 98])
    for t_bus, sid, q in goals:
        assert abs(q) <= LIMIT_RAD  # never beyond the hardware file's limits
        t = t_bus + offset
        k = int(np.searchsorted(sent_t, t, side="right"))
        prev = previous.get(sid, q)
        previous[sid] = q
        if k == 0:
            continue  # goals written before the first command (the present pose at enable)
        # the newest commands when it was written (bus time follows the host clock only when
        # the sim syncs, so a log time may trail the write by a few cycles: look both ways;
        # beside another suite and two CPU hogs a goal still headed for one more than 3 back)
        recent = sent_q[max(k - 10, 0):k + 3, sid - 1]
        if np.any(np.abs(rearmed - t_bus) < 0.1):
            continue  # the stream re-armed a tripped Bus Watchdog: goal reset to present
        checked += 1
        # The safety property, on any host: every goal is either exactly one of the newest
        # commands (to the tick), or a step the safety gate trimmed after a late cycle, which
        # lies between the previous goal and the commands, never beyond (no overshoot, no
        # jump). How many goals are trimmed is a function of the host's speed (a loaded run
        # trimmed 88 of 438), so the share that matches is not asserted here.
        if np.min(np.abs(recent - q)) > 0.51 * RAD_PER_TICK:
            lo, hi = min(prev, recent.min()), max(prev, recent.max())
            assert lo - RAD_PER_TICK <= q <= hi + RAD_PER_TICK, (
                f"goal {q:.4f} of servo {sid} at {t - rec.t0:.3f} s is neither a recent "
                f"command {recent.round(4)} nor between it and the previous goal {prev:.4f}")
    assert checked > 0.7 * len(goals)
    # and a trimmed arm catches up: the player waits for the final goal, so the last goal
    # each servo got is the clip's last key (to the tick)
    last = {sid: q for _, sid, q in goals}
    for sid, q_end in zip((1, 2, 3), keys[-1][1]):
        assert abs(last[sid] - q_end) <= 0.51 * RAD_PER_TICK
    # the middle key itself went out on the bus (servo 1: 0.6 rad)
    near = [q for t_bus, sid, q in goals
            if sid == 1 and abs(t_bus + offset - rec.t0 - t_key) < 0.05]
    assert near and min(abs(q - 0.6) for q in near) <= RAD_PER_TICK


def test_too_fast_clip_is_refused_before_any_goal_is_sent(tmp_path, capsys):
    path = _clip(tmp_path, [(0.0, [0.0, 0.0, 0.0]), (0.5, [2.0, 0.0, 0.0])])  # ~6 rad/s
    bus = _bus()
    with bus.serve_pty() as port:
        with pytest.raises(LimitViolation,
                           match=r"joint 'j1' speed at t = 0\.000 s = 229\.183 deg/s"):
            prepare(path, str(HW))
        assert main(["replay", str(path), "--hardware", str(HW), "--port", port]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("armik: error: clip 'test': joint 'j1' speed at t = ")
    assert "is outside [-120, 120] deg/s" in err[0] and "--time-scale" in err[0]
    assert list(bus.log) == []  # nothing at all reached the bus
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)


def test_replay_with_view_shows_the_commanded_pose_and_ends_with_the_clip(tmp_path,
                                                                          monkeypatch):
    from armik.cli.replay import replay_with_view

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    keys = [(0.0, [0.0, 0.0, 0.0]), (0.5, [0.3, -0.2, 0.1]), (1.0, [0.1, 0.1, 0.1])]
    path = _clip(tmp_path, keys)
    bus = _bus()
    with bus.serve_pty() as port:
        rec = replay_with_view(prepare(path, _calm_hw(tmp_path)), port=port, status=io.StringIO(),
                               retries=RETRIES,
                               max_frames=2000)
    assert not rec.stopped
    assert rec.sent[-1][0] - rec.t0 == pytest.approx(rec.plan.duration)
    np.testing.assert_allclose(rec.sent[-1][1], [0.1, 0.1, 0.1])
    last = {sid: q for _, sid, q in _goals(bus)}
    for sid in (1, 2, 3):
        assert abs(last[sid] - 0.1) <= RAD_PER_TICK
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)  # off at the end


def test_closing_the_view_stops_the_replay_and_torque_goes_off(tmp_path, monkeypatch):
    from armik.cli.replay import replay_with_view

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    # a 30 s clip: five frames of a window take well under a second, and can take several on a
    # loaded host; either way the replay must stop long before the clip ends
    keys = [(0.0, [0.0, 0.0, 0.0]), (30.0, [0.5, 0.0, 0.0])]
    path = _clip(tmp_path, keys)
    bus = _bus()
    with bus.serve_pty() as port:
        rec = replay_with_view(prepare(path, _calm_hw(tmp_path)), port=port, status=io.StringIO(),
                               retries=RETRIES,
                               max_frames=5)  # the window closes after 5 frames
    assert rec.stopped
    assert not rec.sent or rec.sent[-1][0] - rec.t0 < 10.0  # stopped long before its 30 s
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)


def test_record_by_hand_then_reduce_to_keyframes(tmp_path):
    import threading

    from armik.anim.sampler import ClipSampler
    from armik.cli.replay import record
    from armik.model.clipfile import load_clip

    bus = _bus()
    done = threading.Event()

    def hand():  # servo 1 swings +0.5 rad and back over 1.2 s, servo 3 turns -0.3 rad
        t0 = time.monotonic()
        moved = np.zeros(3)
        while not done.is_set():
            u = min((time.monotonic() - t0) / 1.2, 1.0)
            want = np.array([0.5 * math.sin(math.pi * u), 0.0, -0.3 * u]) / RAD_PER_TICK
            step = want - moved
            for k in (0, 2):
                if abs(step[k]) >= 1:
                    bus.servo(k + 1).move_by_hand(round(step[k]))
                    moved[k] += round(step[k])
            time.sleep(0.005)

    out = tmp_path / "rec.toml"
    with bus.serve_pty() as port:
        mover = threading.Thread(target=hand)
        mover.start()
        try:
            rec = record(str(HW), out, port=port, seconds=1.6, tol_deg=0.5,
                         status=io.StringIO(), retries=RETRIES)
        finally:
            done.set()
            mover.join()
    # sampled all through the 1.6 s (at the stream's rate: ~100 Hz idle, 30-60 Hz on a loaded
    # host; the rate is measured in benchmarks/)
    assert len(rec.times) >= 30 and rec.times[-1] - rec.times[0] >= 1.4
    assert rec.poses[:, 0].max() == pytest.approx(0.5, abs=0.03)  # the swing was seen
    assert rec.poses[-1, 2] == pytest.approx(-0.3, abs=0.01)
    clip = load_clip(out)
    assert clip == rec.clip and 3 <= len(clip.keys) <= len(rec.times) // 3
    P = ClipSampler(clip).sample_many(rec.times)[0]
    assert np.abs(P - rec.poses).max() <= math.radians(0.5) + 1e-9
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)


class _DropWhenRecording(io.StringIO):
    """record()'s status: when it says "recording:" (the stream is running), servo 2 drops
    its next ``count`` replies (a burst of timeouts, as a starved or noisy bus gives)."""

    def __init__(self, bus, count):
        super().__init__()
        self.bus, self.count, self.injected = bus, count, False

    def write(self, text):
        if text.startswith("recording:") and not self.injected:
            self.injected = True
            self.bus.inject(2, sim.faults.DropReplies(count=self.count))
        return super().write(text)


@pytest.mark.parametrize(("retries", "burst", "survives"), [(4, 30, False), (9, 8, True)])
def test_record_retries_a_burst_of_timeouts_as_the_stream_does(tmp_path, retries, burst,
                                                              survives):
    # servo 2 loses `burst` replies in a row. A read is tried retries + 1 times, and a stream
    # cycle's read declares the servo lost after max(3, retries + 1) failed cycles: with
    # --retries 4 a burst of 30 is more than either (5 tries, 5 x 5 = 25 replies), so the
    # recording ends with that error; with --retries 9 a burst of 8 is less than one read's
    # 10 tries, so it is ridden out. (Both above the default 2, so that a loaded host's own
    # timeouts do not end the recording first.) Which servo the error names is the fast sync
    # read's business: a reply missing from its chain can be blamed on the servo before it.
    from armik.cli.replay import record
    from armik.errors import BusError

    bus = _bus()
    out = tmp_path / "rec.toml"
    status = _DropWhenRecording(bus, burst)
    with bus.serve_pty() as port:
        if survives:
            rec = record(str(HW), out, port=port, seconds=2.0, status=status, retries=retries)
            # read on past the burst (8 timeouts take ~0.3 s) to the end of the 2 s
            assert rec.times[-1] >= 1.2 and out.exists()
        else:
            with pytest.raises(BusError, match=r"^servo \d \(j\d\) (stopped|did not) "
                                               r"answer.*streaming stopped"):
                record(str(HW), out, port=port, seconds=2.0, status=status, retries=retries)
            assert not out.exists()
    assert status.injected
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)


def test_record_takes_retries_on_the_command_line():
    from armik.cli import build_parser

    args = build_parser().parse_args(["record", "x.toml", "--hardware", str(HW),
                                      "--retries", "7"])
    assert args.retries == 7
    assert build_parser().parse_args(["record", "x.toml", "--hardware", str(HW)]).retries == 2


def test_ctrl_c_during_replay_turns_torque_off(tmp_path):
    keys = [(0.0, [0.0, 0.0, 0.0]), (2.0, [0.4, 0.0, 0.0])]
    path = _clip(tmp_path, keys)
    bus = _bus()
    calls = {"n": 0}

    def sleep(dt):  # the 60th cycle of the playback loop is interrupted, as by Ctrl-C
        calls["n"] += 1
        if calls["n"] == 60:
            raise KeyboardInterrupt
        time.sleep(dt)

    with bus.serve_pty() as port:
        with pytest.raises(KeyboardInterrupt):
            play(prepare(path, _calm_hw(tmp_path)), port=port, status=io.StringIO(), sleep=sleep,
                 retries=RETRIES)
        torque = [s.read_register("Torque Enable") for s in bus.servos]
    assert torque == [0, 0, 0]
    assert _goals(bus)  # it was moving when interrupted


@pytest.mark.parametrize("value", [-1e308, 1e308])
def test_a_key_too_large_for_the_spline_is_refused_before_anything_moves(tmp_path, capsys,
                                                                         value):
    # j1 is a continuous joint (no limit of its own); the spline through 1e308 is NaN, which
    # a `Q < lo` check let through, and the stream then dropped every goal. The clip reader
    # refuses such a key now; the limit check refuses the NaN spline whatever made it.
    from armik.anim.replay import fit_clip
    from armik.cli.replay import replay_limits
    from armik.errors import ArmikError

    path = _clip(tmp_path, [(0.0, [0.0, 0.0, 0.0]), (1.0, [value, 0.0, 0.0]),
                            (2.0, [0.0, 0.0, 0.0])])
    bus = _bus()
    with bus.serve_pty() as port:
        assert main(["replay", str(path), "--hardware", str(HW), "--port", port]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if line.startswith("armik")]
    assert len(err) == 1 and err[0].startswith("armik: error: ") and "joint 'j1'" in err[0]
    assert list(bus.log) == []  # nothing at all reached the bus
    # the same clip, built in memory (no reader in between): refused by the limit check
    model = load_model("planar3")
    clip = empty_clip(model, "test", Interpolation.MONOTONE)
    clip = type(clip)(clip.model, clip.joints, tuple(Keyframe.of(t, q) for t, q in [
        (0.0, [0.0, 0.0, 0.0]), (1.0, [value, 0.0, 0.0]), (2.0, [0.0, 0.0, 0.0])]),
        clip.interpolation, "test")
    from armik.cli.hardware import load_config

    cfg, _ = load_config(str(HW))
    limits, _ = replay_limits(model, cfg)
    with np.errstate(all="ignore"), pytest.raises(ArmikError, match=(
            r"^clip 'test': joint 'j1' is nan at t = 0\.000 s \(its keys are too large for the "
            r"spline to be computed\); fix the keys before replaying$")):
        fit_clip(clip, limits)


class _Plan:
    """A replay plan whose pose turns NaN for servo 2 after ``bad_after`` seconds."""

    def __init__(self, bad_after):
        self.bad_after = bad_after
        self.duration = 1.0

    def pose(self, t):
        return np.array([0.1 * t, np.nan if t > self.bad_after else 0.0, 0.0])

    def segment_at(self, t):
        class S:
            label = "clip"
        return S()


def test_the_player_fails_loudly_on_a_pose_that_is_not_finite(tmp_path):
    from armik.cli.hardware import load_config
    from armik.errors import ArmikError
    from armik.hardware.arm import Arm
    from armik.hardware.player import Player
    from armik.hardware.stream import Stream

    cfg, catalog = load_config(_calm_hw(tmp_path))
    bus = _bus()
    with bus.serve_pty() as port:
        with Arm(cfg, catalog, port=port, retries=RETRIES) as arm, Stream(arm) as stream:
            player = Player(stream, [0, 1, 2], name="p", out=io.StringIO(),
                            clock=time.monotonic, sleep=time.sleep)
            player.present()
            with pytest.raises(ArmikError, match=r"^replay p: the pose for servo 2 at t = "
                               r"0\.[23]\d\d s is nan, not a finite number; nothing more is sent"):
                player.play(_Plan(0.2))
            assert stream.dropped == 0  # refused before the stream saw it
            # and a goal the stream itself dropped ends a replay too
            stream.command(np.array([np.nan, 0.0, 0.0]))
            with pytest.raises(ArmikError, match=r"the stream dropped 1 goal\(s\) that were not "
                                                 "finite"):
                player.play(_Plan(5.0))
    assert all(s.read_register("Torque Enable") == 0 for s in bus.servos)


class _StarvedStream:
    """A stream on a starved host, on a fake clock: a cycle runs every ``cycle_s`` [s] (not
    its nominal 10 ms) and its gate moves the goal at most ``step`` [rad] a cycle toward the
    command, so the written goal trails the commands and catches up only cycles later."""

    period = 0.01

    def __init__(self, cycle_s, step):
        from types import SimpleNamespace

        from armik.hardware.stream import StreamState

        self.cycle_s, self.step = cycle_s, step
        self.now = 0.0
        self.next_cycle = cycle_s
        self.cycles = 0
        self.state = StreamState.RUNNING
        self.dropped, self.message = 0, ""
        self.arm = SimpleNamespace(ids=(1,))
        self.target = self.last = np.zeros(1)

    def clock(self):
        return self.now

    def sleep(self, dt):
        self.now += max(dt, 1e-6)
        while self.now >= self.next_cycle:
            self.next_cycle += self.cycle_s
            self.cycles += 1
            gap = self.target - self.last
            self.last = (self.target.copy() if np.all(np.abs(gap) <= self.step)
                         else self.last + np.clip(gap, -self.step, self.step))

    def command(self, q):
        self.target = np.array(q, dtype=np.float64)

    def sent_goal(self, q):
        return bool(np.array_equal(self.last, q))

    def stats(self):
        from types import SimpleNamespace

        return SimpleNamespace(cycles=self.cycles)


class _Ramp:
    """0 -> 0.5 rad over 0.5 s."""

    duration = 0.5

    def pose(self, t):
        return np.array([t])

    def segment_at(self, t):
        return _Plan(1.0).segment_at(t)


def _starved_play(cycle_s, step, **kw):
    from armik.hardware.player import Player

    stream = _StarvedStream(cycle_s, step)
    player = Player(stream, [0], name="p", out=io.StringIO(), clock=stream.clock,
                    sleep=stream.sleep, **kw)
    rec = player.play(_Ramp())
    return stream, rec


def test_the_player_waits_for_the_final_goal_however_slowly_the_stream_cycles():
    # 10 cycles a second instead of 100, 0.01 rad a cycle: the goal is at ~0.05 rad when the
    # 0.5 s ramp ends and reaches 0.5 rad 45 cycles = 4.5 s later, well past the 2 s of wall
    # clock the player used to wait (it then left the last goal at 0.083 of 0.1 on a loaded
    # host); counted in cycles, the wait is the same 200 cycles on any host
    stream, rec = _starved_play(0.1, 0.01)
    assert rec.sent[-1][1][0] == 0.5 and not rec.stopped
    assert stream.last[0] == 0.5  # the final goal was written
    assert 4.0 < stream.now < 6.0  # and the wait ended as soon as it was


def test_the_players_wait_for_the_final_goal_is_bounded_in_cycles_and_in_time():
    # a gate that never lets the goal move: the wait ends after settle_cycles cycles (here
    # 50 cycles of 0.1 s = 5 s), not at the 30 s safety net
    stream, _ = _starved_play(0.1, 0.0, settle_cycles=50)
    assert stream.last[0] == 0.0 and 50 <= stream.cycles <= 57
    assert 5.0 < stream.now < 6.0
    # a stream that stops cycling altogether: the wall-clock safety net ends the wait
    stream, _ = _starved_play(math.inf, 0.01, settle_s=3.0)
    assert stream.cycles == 0 and 3.5 <= stream.now < 3.6

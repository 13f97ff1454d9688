"""Link recovery against sim/'s fault injection: a servo unplugged, silent or power-cycled is
named once, the others are made safe, T is refused while it is missing, and the stream comes
back by itself when it answers (re-armed from where it stands, unless E was pressed)."""

from __future__ import annotations

import numpy as np
import pytest

import armik
from armik.cli.hardware_view import MirrorExtension
from armik.hardware.arm import Arm
from armik.hardware.link import HardwareLink
from armik.hardware.stream import Stream, StreamState, Torque
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext
from armik.viewer.input import Action
from sim import ClearFaults, Silent

from .conftest import sim_for, wait_for

pytestmark = pytest.mark.timeout(90)


class Session:
    def __init__(self, q):
        self.q = np.array(q, dtype=float)

    def set_q(self, q, *, record=True):
        self.q = np.array(q, dtype=float)


@pytest.fixture
def desk(desk_cfg, catalog, serve):
    model = armik.load_model("desk_arm")
    bus = sim_for(desk_cfg)
    port = serve(bus)
    with Arm(desk_cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=5, reconnect=True) as stream:
        index = [model.joint_slice(s.joint).start for s in desk_cfg.servos]
        link = HardwareLink(stream, index, model.dof)
        wait_for(lambda: stream.state is StreamState.RUNNING and stream.stats().cycles > 2,
                 5.0, "the stream to run")
        yield model, bus, arm, stream, link


def drive_to(link, bus, arm, q, what):
    want = np.round(arm.tick_map.to_ticks(q[link.q_index])).astype(int)

    def reached():
        link.send(q)
        return all(bus.servo(s.id).read_register("Goal Position") == want[k]
                   for k, s in enumerate(arm.servos))

    wait_for(reached, 10.0, what)


def test_an_unplugged_servo_is_named_once_and_rearmed_after_a_power_cycle(desk, monkeypatch):
    model, bus, arm, stream, link = desk
    q = np.zeros(model.dof)
    q[link.q_index] = [0.2, -0.1, 0.1, 0.0, 0.0]
    drive_to(link, bus, arm, q, "the first pose")
    bus.unplug(14)
    wait_for(lambda: stream.state is StreamState.RECONNECTING, 10.0, "reconnecting")
    named = stream.message
    assert named.startswith("servo 14 (joint4) stopped answering (5 cycles in a row")
    assert named.endswith("; torque is off on the other servos; reconnecting: armik re-arms it "
                          "when it answers again (E keeps torque off)")
    assert not any(bus.servo(i).torque_on for i in arm.ids)
    st = link.status()
    assert st.reconnecting and not st.connected and st.missing == ("servo 14 (joint4)",)
    assert st.state == "reconnecting"
    # T refuses with one line and leaves the pose on screen alone
    ext = MirrorExtension(link)
    user_q = q.copy()
    user_q[link.q_index[0]] = 0.5  # the user has dragged on meanwhile
    ctx = ViewerContext(session=Session(user_q), camera=Camera(), link=link)
    assert ext.on_action(Action.TOGGLE_TORQUE, ctx)
    assert ctx.active_messages()[-1] == (
        "torque stays off: servo 14 (joint4) is not answering; the link reconnects by itself "
        "when it answers (check its cable and power)")
    np.testing.assert_array_equal(ctx.session.q, user_q)
    # the pings go on (backoff) and the message is not repeated
    n = len(bus.log)
    wait_for(lambda: sum(e.name == "PING" and e.servo_id == 14 for e in list(bus.log)[n:]) >= 3,
             10.0, "pings for the lost servo")
    pings = [e.time for e in list(bus.log)[n:] if e.name == "PING" and e.servo_id == 14]
    # backoff: 0.1 s before the first round, then 0.2, 0.4 ... (a busy host only adds to it)
    assert pings[1] - pings[0] >= 0.19 and pings[2] - pings[1] >= 0.39
    assert stream.message == named
    assert not any(bus.servo(i).torque_on for i in arm.ids)
    # the HUD says so (the viewer's own link line)
    from armik.viewer.app import ViewerApp

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    app = ViewerApp([model], link=link, extensions=[ext])
    with app:
        q0 = app.session.q.copy()
        app.frame(1 / 60)
        app.frame(1 / 60)
        top, _ = app.hud_text()
        assert any(line.startswith("link reconnecting  torque off") for line in top), top
        np.testing.assert_array_equal(app.session.q, q0)  # the pose on screen is untouched
    # it comes back after a power cycle, moved by hand while it was off
    bus.servo(14).move_by_hand(200)
    bus.servo(14).write_register("Profile Velocity", 0)
    bus.replug(14)  # RAM defaults, torque off
    wait_for(lambda: stream.state is StreamState.RUNNING, 10.0, "the stream to resume")
    assert stream.message == ("servo 14 (joint4) answers again: reconnected; torque back on "
                              "from where the servos stand (soft start)")
    assert all(bus.servo(i).torque_on for i in arm.ids)
    assert bus.servo(14).read_register("Profile Velocity") == arm.servos[3].profile_velocity
    assert bus.servo(14).read_register("Bus Watchdog") == arm.config.bus.watchdog_units
    # re-armed from where it stands: its first goal after the re-arm is its present position
    assert stream.stats().reconnects == 1
    # and every servo follows the screen again
    q2 = q.copy()
    q2[link.q_index] = [0.1, 0.1, 0.0, -0.1, 0.0]
    drive_to(link, bus, arm, q2, "goals to every servo after the reconnect")
    assert link.status().connected and link.status().torque_on


def test_the_rearm_starts_where_the_servo_stands(desk):
    model, bus, _arm, stream, link = desk
    bus.unplug(14)
    wait_for(lambda: stream.state is StreamState.RECONNECTING, 10.0, "reconnecting")
    bus.servo(14).move_by_hand(300)  # the wrist moved while it had no power
    stood = round(bus.servo(14).read_register("Present Position"))
    n = len(bus.log)
    bus.replug(14)
    wait_for(lambda: stream.state is StreamState.RUNNING, 10.0, "the stream to resume")

    def sent():
        link.send(np.zeros(model.dof))  # the screen still shows the wrist at 0
        return [e.value for e in list(bus.log)[n:] if e.servo_id == 14 and e.address == 116]

    wait_for(lambda: len(sent()) >= 20, 10.0, "20 goals for the servo")
    goals = sent()
    assert abs(goals[0] - stood) <= 1  # Goal = Present before torque on: no jump
    steps = np.abs(np.diff(goals[:20]))
    # the soft start: 30 deg/s is 3.4 ticks a 10 ms cycle. Under a host stall the servo can
    # see two cycles' steps in one write (once at load 20 on 2 cores: one step of 6 ticks);
    # never more than the joint's own bound (as test_stream_sim's test_mirroring_follows)
    k = _arm.servos.index(next(s for s in _arm.servos if s.id == 14))
    assert steps.max() <= _arm.gate.max_step[k]
    assert np.count_nonzero(steps > 4) <= 1, steps


def test_emergency_stop_while_missing_keeps_torque_off_after_the_reconnect(desk):
    _model, bus, arm, stream, link = desk
    bus.inject(12, Silent())  # a broken data line: no power loss
    wait_for(lambda: stream.state is StreamState.RECONNECTING, 10.0, "reconnecting")
    assert stream.message.startswith("servo 12 (joint2) stopped answering")
    link.emergency_stop()
    assert stream.torque is Torque.OFF
    bus.inject(12, ClearFaults())
    wait_for(lambda: stream.state is StreamState.LIMP, 10.0, "the stream to resume, limp")
    assert stream.message == ("servo 12 (joint2) answers again: reconnected; torque stays off "
                              "(T: on)")
    assert not any(bus.servo(i).torque_on for i in arm.ids)
    st = link.status()
    assert st.connected and not st.torque_on
    # now T works again, and present positions are read for every servo
    link.set_torque(True)
    wait_for(lambda: all(bus.servo(i).torque_on for i in arm.ids), 5.0, "torque on")


def test_without_reconnect_a_lost_servo_still_ends_the_stream(desk_cfg, catalog, serve):
    bus = sim_for(desk_cfg)
    port = serve(bus)
    with Arm(desk_cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=5) as stream:
        wait_for(lambda: stream.stats().cycles > 2, 5.0, "cycles")
        bus.unplug(11)
        wait_for(lambda: stream.state is StreamState.STOPPED, 10.0, "the stream to stop")
        bus.replug(11)
        link = HardwareLink(stream, [0, 1, 2, 3, 4], 6)
        assert link.status().state == "DISCONNECTED"
        # T refuses: nothing answers for the link any more
        ext = MirrorExtension(link)
        ctx = ViewerContext(session=Session(np.full(6, 0.3)), camera=Camera(), link=link)
        assert ext.on_action(Action.TOGGLE_TORQUE, ctx)
        assert ctx.active_messages()[-1].startswith("torque stays off: the link is down (servo 11")
        assert ctx.active_messages()[-1].endswith("; restart armik")
        np.testing.assert_array_equal(ctx.session.q, np.full(6, 0.3))
        assert not any(bus.servo(i).torque_on for i in arm.ids)


class _Link:
    """A link that is waiting for servo 14 (as HardwareLink reports it while reconnecting)."""

    def __init__(self):
        from armik.control.io import LinkStatus

        self.st = LinkStatus(False, False, False, 0.0, 0.0, reconnecting=True,
                             missing=("servo 14 (joint4)",))
        self.calls = []

    def status(self):
        return self.st

    def read(self):
        return np.full(6, 0.7)  # the servos' stale pose: must not replace the user's

    def set_torque(self, on):
        self.calls.append(on)


def test_the_viewers_own_t_key_refuses_too_and_keeps_the_pose():
    from types import SimpleNamespace

    from armik.viewer.actions import _link_action

    link = _Link()
    ctx = ViewerContext(session=Session(np.full(6, 0.1)), camera=Camera(), link=link)
    app = SimpleNamespace(link=link, session=ctx.session, ctx=ctx)
    assert _link_action(app, Action.TOGGLE_TORQUE)
    assert link.calls == []  # nothing asked of the servos
    np.testing.assert_array_equal(ctx.session.q, np.full(6, 0.1))
    assert ctx.active_messages()[-1].startswith("torque stays off: servo 14 (joint4) is not "
                                                "answering")
    assert link.st.state == "reconnecting"


def test_a_power_blip_too_short_to_lose_the_servo_is_noticed_and_rearmed(desk):
    model, bus, arm, stream, link = desk
    assert bus.servo(13).read_register("Bus Watchdog") == arm.config.bus.watchdog_units
    bus.servo(13).write_register("Profile Velocity", 7)  # to see it written again
    bus.unplug(13)
    bus.replug(13)  # back at once: RAM defaults, torque off, watchdog 0
    assert not bus.servo(13).torque_on
    said = ("servo 13 (joint3) lost power for a moment (torque off, settings reset); "
            "configured again, torque back on from where the servos stand (soft start)")
    wait_for(lambda: stream.message == said, 10.0, "the blip to be noticed")
    assert bus.servo(13).torque_on
    assert bus.servo(13).read_register("Bus Watchdog") == arm.config.bus.watchdog_units
    assert bus.servo(13).read_register("Profile Velocity") == arm.servos[2].profile_velocity
    assert stream.state is StreamState.RUNNING and stream.stats().reconnects == 1
    q = np.zeros(model.dof)
    q[link.q_index] = [0.0, 0.0, 0.2, 0.0, 0.0]
    drive_to(link, bus, arm, q, "goals to the re-armed servo")


def test_before_the_stream_starts_the_link_is_connecting(desk_cfg, catalog):
    from armik.control.io import torque_refusal

    arm = Arm(desk_cfg, catalog, port="/dev/null-not-opened")  # constructors do no I/O
    link = HardwareLink(Stream(arm), [0, 1, 2, 3, 4], 6)
    st = link.status()
    assert st.state == "connecting" and not st.connected and not st.torque_on
    assert torque_refusal(st) == ("torque stays off: the link is still connecting; try again "
                                  "in a moment")


def test_the_backoff_doubles_up_to_its_cap():
    import itertools

    from armik.hardware.recovery import FIRST_S, MAX_S, Reconnect, backoff

    assert (FIRST_S, MAX_S) == (0.1, 2.0)
    waits = list(itertools.islice(backoff(), 8))
    assert waits == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.6, 2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="need 0 < first <= max"):
        Reconnect(None, None, first_s=3.0, max_s=2.0)  # type: ignore[arg-type]

"""The arm against sim/ over a pty with the real SDK: connect checks, config, torque off."""

from __future__ import annotations

import numpy as np
import pytest

from armik.errors import BusError, LimitViolation, ServoTimeout
from armik.hardware.arm import Arm
from sim import SimBus, SimServo

from .conftest import sim_for

pytestmark = pytest.mark.timeout(60)

EEPROM_ITEMS = ("Return Delay Time", "Drive Mode", "Operating Mode", "Max Position Limit",
                "Min Position Limit")


def test_connect_configures_and_exit_turns_torque_off(desk_cfg, catalog, serve):
    bus = sim_for(desk_cfg)
    port = serve(bus)
    with Arm(desk_cfg, catalog, port=port, retries=5) as arm:
        for k, s in enumerate(desk_cfg.servos):
            sv = bus.servo(s.id)
            assert sv.read_register("Return Delay Time") == 0
            assert sv.read_register("Operating Mode") == 3
            assert sv.read_register("Min Position Limit") == int(arm.gate.lower[k])
            assert sv.read_register("Max Position Limit") == int(arm.gate.upper[k])
        arm.enable()
        assert all(bus.servo(i).torque_on for i in desk_cfg.ids)
        assert all(bus.servo(i).read_register("Bus Watchdog") == 15 for i in desk_cfg.ids)
    assert not any(bus.servo(i).torque_on for i in desk_cfg.ids)
    assert all(bus.servo(i).read_register("Bus Watchdog") == 0 for i in desk_cfg.ids)


def eeprom_writes(bus: SimBus, since: int) -> list:
    """EEPROM writes logged after entry ``since``; a write the bus retried (its status came
    after the SDK's timeout on a loaded host) is the same write, counted once."""
    entries = list(bus.log)[since:]
    out, seen = [], set()
    for e in entries:
        if e.name == "WRITE" and e.address is not None and e.address < 64:
            key = (e.servo_id, e.address, e.data)
            if key not in seen:
                seen.add(key)
                out.append(e)
    return out


def test_eeprom_written_only_where_different_and_with_torque_off(desk_cfg, catalog, serve):
    bus = sim_for(desk_cfg)
    port = serve(bus)
    with Arm(desk_cfg, catalog, port=port, retries=5):
        pass
    first = eeprom_writes(bus, 0)
    # factory RDT 250 -> 0 and limits 0/4095 -> the file's: 3 writes per servo (mode is 3)
    assert len(first) == 3 * len(desk_cfg.servos)
    n = len(bus.log)
    bus.servo(12).write_register("Torque Enable", 1)  # someone left torque on
    with Arm(desk_cfg, catalog, port=port, retries=5):
        pass
    assert eeprom_writes(bus, n) == []  # nothing differs: torque was not even touched
    assert bus.servo(12).read_register("Return Delay Time") == 0
    # one servo with a stale value and torque on: torque off first, then the one write
    bus.servo(13).write_register("Return Delay Time", 250)
    bus.servo(13).write_register("Torque Enable", 1)
    n = len(bus.log)
    with Arm(desk_cfg, catalog, port=port, retries=5):
        after = [e for e in list(bus.log)[n:] if e.servo_id == 13 and e.name == "WRITE"]
        torque_off = next(i for i, e in enumerate(after) if e.address == 64 and e.value == 0)
        rdt = next(i for i, e in enumerate(after) if e.address == 9)
        assert torque_off < rdt and after[rdt].value == 0
    assert len(eeprom_writes(bus, n)) == 1


def test_model_number_mismatch_names_the_servo(desk_cfg, catalog, serve):
    servos = [SimServo(s.id, "XL430-W250" if s.id == 12 else s.model) for s in desk_cfg.servos]
    port = serve(SimBus(servos, baud=1_000_000))
    with pytest.raises(BusError, match=r"^servo 12 \(joint2\) is a XL430-W250 \(model number "
                       r"1060\) but .*desk_arm\.toml says XM430-W350 \(model number 1020\); fix "
                       r"the model in the file or check the servo's ID$"):
        Arm(desk_cfg, catalog, port=port, retries=5).connect()


def test_missing_servo_names_it_and_the_ones_that_answered(desk_cfg, catalog, serve):
    servos = [SimServo(s.id, s.model) for s in desk_cfg.servos if s.id != 13]
    port = serve(SimBus(servos, baud=1_000_000))
    with pytest.raises(ServoTimeout, match=rf"^servo 13 \(joint3\) did not answer a ping at "
                       rf"1000000 baud on {port}; servos 11, 12, 14, 15 did; check its cable and "
                       r"ID \('armik scan'\)$"):
        Arm(desk_cfg, catalog, port=port, retries=5).connect()


def test_wrong_baud_suggests_scan(desk_cfg, catalog, serve):
    servos = [SimServo(s.id, s.model) for s in desk_cfg.servos]
    port = serve(SimBus(servos, baud=57600))
    with pytest.raises(ServoTimeout, match=rf"^no servo answered at 1000000 baud on {port} "
                       r"\(tried IDs 11, 12, 13, 14, 15\); check power and wiring; 'armik scan "
                       r"--all-bauds' finds them at any baud$"):
        Arm(desk_cfg, catalog, port=port, retries=5).connect()


def test_servo_outside_its_limits_refuses_to_start(planar_cfg, catalog, serve):
    bus = sim_for(planar_cfg)
    bus.servo(2).move_by_hand(2048 + 1900 - bus.servo(2).position)  # about 167 deg
    port = serve(bus)
    with pytest.raises(LimitViolation, match=r"^servo 2 \(j2\) rests at = 16[67]\.\d+ deg is "
                       r"outside \[-150, 150\] deg; move it inside its limits by hand"):
        Arm(planar_cfg, catalog, port=port, retries=5).connect()
    assert not bus.servo(2).torque_on


def test_enable_does_not_jump(planar_cfg, catalog, serve):
    bus = sim_for(planar_cfg)
    bus.servo(1).write_register("Goal Position", 100)  # a stale goal from an earlier program
    bus.servo(1).move_by_hand(300)
    port = serve(bus)
    with Arm(planar_cfg, catalog, port=port, retries=5) as arm:
        present = arm.enable()
        assert present[0] == 2348
        assert bus.servo(1).read_register("Goal Position") == 2348
        assert np.array_equal(arm.read_positions(), present)


def test_torque_off_when_the_block_raises(planar_cfg, catalog, serve):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    with pytest.raises(RuntimeError, match="boom"):
        with Arm(planar_cfg, catalog, port=port, retries=5) as arm:
            arm.enable()
            assert all(bus.servo(i).torque_on for i in planar_cfg.ids)
            raise RuntimeError("boom")
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)
    assert not arm.bus.is_open


def test_stuck_sdk_port_flag_is_recovered(planar_cfg, catalog, serve):
    port = serve(sim_for(planar_cfg))
    with Arm(planar_cfg, catalog, port=port, retries=5) as arm:
        arm.bus._port.is_using = True  # as left by an exception in the middle of a transaction
        assert arm.read_positions().tolist() == [2048, 2048, 2048]


def test_a_servo_silent_for_the_first_pings_is_asked_again(desk_cfg, catalog, serve):
    # a reply lost at connect (a servo still booting, or a busy host) is not a missing servo:
    # the silent ones are pinged again for CONNECT_PATIENCE_S before connect gives up
    from sim.faults import parse_fault

    bus = sim_for(desk_cfg)
    port = serve(bus)
    bus.inject(11, parse_fault("11:drop:3")[1])  # 3 replies lost: more than one round's 2 tries
    with Arm(desk_cfg, catalog, port=port, retries=1) as arm:
        assert arm.connected
    pings = [e for e in bus.log if e.name == "PING" and e.servo_id == 11]
    assert len(pings) >= 4


def test_a_silent_servo_is_asked_again_even_when_its_retries_took_the_whole_patience(
        desk_cfg, catalog, serve, monkeypatch):
    # on a pty a silent servo's tries take 250 ms each: the first round alone can outlast
    # CONNECT_PATIENCE_S. It is still asked CONNECT_ROUNDS times in all.
    from armik.hardware import arm as arm_module
    from sim.faults import parse_fault

    monkeypatch.setattr(arm_module, "CONNECT_PATIENCE_S", 0.0)  # the patience is spent at once
    bus = sim_for(desk_cfg)
    port = serve(bus)
    bus.inject(11, parse_fault("11:drop:2")[1])  # lost: the first two rounds' one try each
    with Arm(desk_cfg, catalog, port=port, retries=0) as arm:
        assert arm.connected
    assert len([e for e in bus.log if e.name == "PING" and e.servo_id == 11]) == 3

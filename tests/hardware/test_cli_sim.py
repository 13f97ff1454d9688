"""The hardware commands as subprocesses against sim/: torque off after SIGINT, the watchdog
after SIGKILL, scan at a non-default baud, calibration round trip, setup-motors."""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from armik.hardware.arm import Arm
from armik.hardware.calibration import calibration_path, load_calibration
from armik.hardware.config import load_hardware
from sim import SimBus, SimServo

from .conftest import HW, ROOT, sim_for, wait_for

pytestmark = pytest.mark.timeout(60)


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}


@contextmanager
def armik_running(*args: str, **env: str) -> Iterator[subprocess.Popen[str]]:
    """``python -m armik *args`` in the background (extra environment ``env``), killed on the
    way out if it is still running."""
    p = subprocess.Popen([sys.executable, "-m", "armik", *args], cwd=ROOT, env=_env(**env),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()


def run_armik(*args: str, timeout: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "armik", *args], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def streaming(bus, ids):
    return all(bus.servo(i).torque_on for i in ids)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_torque_off_after_a_signal_to_a_running_mirror(planar_cfg, serve, sig):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    # --retries 20 (lost after 21 failed cycles): the mirror's loss detection is not under test
    # here, and a loaded host can starve the sim's pty thread for a few 34 ms SDK timeouts
    with armik_running("mirror", "--hardware", "planar3", "--port", port, "--no-view",
                       "--pose-deg", "10,-20,30", "--retries", "20") as p:
        wait_for(lambda: streaming(bus, planar_cfg.ids) or p.poll() is not None, 20, "torque on")
        assert p.poll() is None, p.stderr.read()
        try:  # 1 s at the 30 deg/s soft start; a fired watchdog restarts it where it stopped
            wait_for(lambda: abs(bus.servo(3).read_register("Goal Position") - 2389) <= 1
                     or p.poll() is not None, 30, "the pose to reach the servos")
        except AssertionError:
            p.send_signal(signal.SIGINT)
            raise AssertionError(f"{bus.servo(3).read_register('Goal Position')}: "
                                 f"{p.communicate(timeout=10)}") from None
        assert p.poll() is None, p.communicate()
        p.send_signal(sig)
        try:
            out, err = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate(timeout=10)
            raise AssertionError(f"no exit 20 s after {sig!r}:\n{out}\n{err}") from None
    assert p.returncode == 130, err
    assert err.strip().endswith("armik: interrupted")
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)


def test_torque_off_after_a_normal_exit(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    r = run_armik("mirror", "--hardware", "planar3", "--port", port, "--no-view", "--seconds",
                  "0.5", "--retries", "5")
    assert r.returncode == 0, r.stderr
    assert "streaming; Ctrl-C stops (torque goes off)" in r.stdout
    assert any(bus.servo(i).read_register("Goal Position") for i in planar_cfg.ids)
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)


def test_hold_keeps_torque_and_disarms_the_watchdog(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    r = run_armik("mirror", "--hardware", "planar3", "--port", port, "--no-view", "--seconds",
                  "0.3", "--hold", "--retries", "5")
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)  # longer than the 100 ms watchdog
    assert all(bus.servo(i).torque_on for i in planar_cfg.ids)
    assert all(bus.servo(i).read_register("Bus Watchdog") == 0 for i in planar_cfg.ids)


def test_watchdog_stops_the_servos_when_the_streamer_is_killed(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    # a long move: still under way when killed
    with armik_running("mirror", "--hardware", "planar3", "--port", port, "--no-view",
                       "--pose-deg", "90,0,0", "--retries", "5") as p:
        wait_for(lambda: streaming(bus, planar_cfg.ids) or p.poll() is not None, 20, "torque on")
        wait_for(lambda: bus.servo(1).read_register("Present Position") > 2100, 10, "motion")
        p.kill()
        p.wait(timeout=10)
    time.sleep(0.25)  # > watchdog_ms = 100
    wd = [bus.servo(i).read_register("Bus Watchdog") for i in planar_cfg.ids]
    assert all(w in (-1, 255) for w in wd), wd  # the watchdog fired on every servo
    p1 = bus.servo(1).read_register("Present Position")
    time.sleep(0.2)
    assert bus.servo(1).read_register("Present Position") == p1  # stopped, not drifting on
    assert p1 < 2048 + 1024  # it never got to 90 deg


def test_scan_finds_servos_at_a_non_default_baud(serve):
    bus = SimBus([SimServo(3, "XL430-W250"), SimServo(7, "XM430-W350")], baud=115200)
    port = serve(bus)
    r = run_armik("scan", "--port", port, "--all-bauds", "--ids", "0-20")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["id", "model", "number", "firmware", "baud"]
    assert lines[1].split()[:3] == ["3", "XL430-W250", "1060"] and lines[1].split()[4] == "115200"
    assert lines[2].split()[:3] == ["7", "XM430-W350", "1020"] and lines[2].split()[4] == "115200"
    assert lines[3].startswith("2 servo(s) in ")


def test_scan_at_the_wrong_baud_says_so(serve):
    port = serve(SimBus([SimServo(1, "XL430-W250")], baud=115200))
    r = run_armik("scan", "--port", port, "--baud", "57600", "--ids", "0-5")
    assert r.returncode == 2
    assert r.stderr.strip() == (
        f"armik: error: no servo answered on {port} at 57600 baud (IDs 0-5); 'armik scan "
        "--all-bauds' tries every baud rate")


def test_mirror_missing_port_lists_ports():
    r = run_armik("mirror", "--hardware", "planar3", "--port", "/dev/ttyNOPE1", "--no-view")
    assert r.returncode == 2
    assert r.stderr.strip().startswith("armik: error: port /dev/ttyNOPE1 does not exist "
                                       "(ports found: ")


def test_calibration_round_trip(tmp_path, catalog, serve):
    hw = tmp_path / "planar3.toml"
    hw.write_text((HW / "planar3.toml").read_text())
    cfg = load_hardware(hw, catalog)
    bus = sim_for(cfg)
    offsets = {1: 137, 2: -260, 3: 45}
    for sid, d in offsets.items():
        bus.servo(sid).move_by_hand(d)  # the arm held in its zero pose reads these ticks
    port = serve(bus)
    from armik.cli.hardware import run_calibrate

    args = argparse.Namespace(hardware=str(hw), port=port, sweep=False, output=None, retries=5)
    prompts: list[str] = []
    assert run_calibrate(args, ask=lambda p: prompts.append(p) or "") == 0
    assert "hold the arm in its zero pose" in prompts[0]
    cal_file = calibration_path(hw)
    assert cal_file.exists() and hw.read_text() == (HW / "planar3.toml").read_text()
    cal = load_calibration(cal_file, cfg)
    assert cal.zero_ticks() == {sid: 2048 + d for sid, d in offsets.items()}
    assert not any(bus.servo(i).torque_on for i in cfg.ids)
    # with the calibration applied the same pose reads q = 0, and 10 deg is 10 deg
    from armik.cli.hardware import load_config

    cal_cfg, _ = load_config(str(hw))
    with Arm(cal_cfg, catalog, port=port, retries=5) as arm:
        assert np.allclose(arm.tick_map.to_q(arm.read_positions()), 0.0)
        bus.servo(2).move_by_hand(114)  # 10.02 deg
        q = arm.tick_map.to_q(arm.read_positions())
        assert np.degrees(q[1]) == pytest.approx(114 * 360 / 4096)
    # recalibrating replaces the file atomically: no temporary files left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["planar3.calibration.toml",
                                                          "planar3.toml"]


def test_setup_motors_gives_a_new_servo_its_id_and_baud(planar_cfg, catalog, serve):
    bus = SimBus([SimServo(1, "XL430-W250")], baud=57600)  # factory: ID 1 at 57600
    port = serve(bus)
    from armik.hardware.setup import setup_one

    msg = setup_one(port, planar_cfg, planar_cfg.servos[1], catalog, retries=5)
    assert msg == "'j2': now id 2 at 1000000 baud (was id 1 at 57600)"
    s = bus.servos()[0] if callable(bus.servos) else bus.servos[0]
    assert s.read_register("ID") == 2 and s.read_register("Baud Rate") == 3
    assert setup_one(port, planar_cfg, planar_cfg.servos[1], catalog, retries=5) == (
        "'j2': servo already has id 2 at 1000000 baud")


def test_setup_motors_refuses_the_wrong_model(planar_cfg, catalog, serve):
    port = serve(SimBus([SimServo(1, "XM430-W350")], baud=57600))
    from armik.errors import BusError
    from armik.hardware.setup import setup_one

    with pytest.raises(BusError, match=r"^the connected servo \(id 1 at 57600\) is a XM430-W350 "
                       r"\(model number 1020\), but 'j1' needs a XL430-W250$"):
        setup_one(port, planar_cfg, planar_cfg.servos[0], catalog, retries=5)


def test_demo_runs_the_desk_arm_on_a_sim_bus_in_its_own_process():
    r = run_armik("demo", "--no-view", "--seconds", "1.0", "--retries", "5", timeout=60)
    assert r.returncode == 0, r.stderr
    assert "armik: no port given: starting a simulated bus for desk_arm.toml" in r.stderr
    rates = [float(line.split()[1]) for line in r.stdout.splitlines() if line.startswith("rate")]
    assert rates and rates[-1] > 0  # it streamed
    assert "torque on" in r.stdout.splitlines()[-1]


def test_persistent_corruption_at_connect_gives_its_message(planar_cfg, catalog):
    from armik.errors import CorruptPacket
    from sim import CorruptCrc

    # the message is the point, not timing: the in-process port has no server thread a loaded
    # host can starve into timeouts (which would give the "did not answer" message instead)
    bus = sim_for(planar_cfg)
    bus.inject(2, CorruptCrc(50))
    port = "sim://in-process"
    with pytest.raises(CorruptPacket, match=r"^corrupted status packet from servo 2 \(j2\) \(ping\)"
                       rf" on {port}; check the cable and connectors, and that every servo on "
                       r"the bus uses the same baud rate$"):
        Arm(planar_cfg, catalog, port=port, handler=bus.in_process_port(), retries=2).connect()
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)


def test_unknown_hardware_name_suggests():
    r = run_armik("mirror", "--hardware", "desk_ram", "--no-view")
    assert r.returncode == 2
    assert r.stderr.strip().startswith(
        "armik: error: unknown hardware file 'desk_ram' (did you mean 'desk_arm'?); known "
        "hardware files: desk_arm, koch_follower, koch_leader, planar3; or give a .toml file "
        "path, or put desk_ram.toml in ")
    assert r.stderr.count("\n") == 1


def test_calibration_sweep_records_each_joints_range(tmp_path, catalog, serve):
    hw = tmp_path / "planar3.toml"
    hw.write_text((HW / "planar3.toml").read_text())
    cfg = load_hardware(hw, catalog)
    bus = sim_for(cfg)
    port = serve(bus)
    from armik.cli.hardware import run_calibrate

    def ask(prompt: str) -> str:
        if "whole range" in prompt:  # the user sweeps joint 2 by hand, -300 .. +500 ticks
            for d in (-300, 800, -500):
                bus.servo(2).move_by_hand(d)
                # each position stays until the sampler has read the servos twice more (a
                # fixed 0.15 s let a loaded host's sampler miss the -300 end)
                seen = bus.log_count
                wait_for(lambda seen=seen: bus.log_count >= seen + 2 * len(cfg.servos), 30,
                         "the sweep's sampler to read the servos twice")
        return ""

    args = argparse.Namespace(hardware=str(hw), port=port, sweep=True, output=None, retries=5)
    assert run_calibrate(args, ask=ask) == 0
    cal = {s.id: s for s in load_calibration(calibration_path(hw), cfg).servos}
    assert (cal[2].min_tick, cal[2].max_tick) == (2048 - 300, 2048 + 500)
    assert (cal[1].min_tick, cal[1].max_tick) == (2048, 2048)


def test_demo_opens_the_viewer_on_a_sim_bus():
    env_extra = {"SDL_VIDEODRIVER": "offscreen"}
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_extra}
    r = subprocess.run([sys.executable, "-m", "armik", "demo", "--max-frames", "90",
                        "--retries", "5"], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=90)
    assert r.returncode == 0, r.stderr
    assert "starting a simulated bus for desk_arm.toml" in r.stderr


def test_setup_motors_command_walks_the_file(planar_cfg, serve):
    from armik.cli.hardware import run_setup_motors

    bus = SimBus([SimServo(1, "XL430-W250")], baud=57600)
    port = serve(bus)
    servo = bus.servos()[0] if callable(bus.servos) else bus.servos[0]
    asked: list[str] = []

    def ask(prompt: str) -> str:  # the user plugs in the next new servo: a factory-fresh one
        asked.append(prompt)
        if len(asked) > 1:
            servo.write_register("ID", 1)
            servo.write_register("Baud Rate", 1)
        return ""

    args = argparse.Namespace(hardware="planar3", port=port, retries=5)
    assert run_setup_motors(args, ask=ask) == 0
    assert [p.split("'")[1] for p in asked] == ["j1", "j2", "j3"]
    assert servo.read_register("ID") == 3 and servo.read_register("Baud Rate") == 3


def test_ports_marks_dynamixel_adapters(monkeypatch, capsys):
    from types import SimpleNamespace

    from armik.cli.hardware import run_ports
    from armik.hardware import scan as scan_mod

    fake = [SimpleNamespace(device="/dev/ttyUSB0", description="USB <-> Serial Converter",
                            vid=0x0403, pid=0x6014),
            SimpleNamespace(device="/dev/ttyS0", description="n/a", vid=None, pid=None)]
    monkeypatch.setattr(scan_mod.list_ports, "comports", lambda: fake)
    assert run_ports(argparse.Namespace()) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[0] == "/dev/ttyS0" and lines[1].rstrip().endswith("-")
    assert lines[2].startswith("/dev/ttyUSB0") and lines[2].endswith("ROBOTIS U2D2 (FTDI FT232H)")


def test_sigint_to_a_mirror_with_its_viewer_window(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    port = serve(bus)
    with armik_running("mirror", "--hardware", "planar3", "--port", port, "--retries", "5",
                       SDL_VIDEODRIVER="offscreen") as p:
        wait_for(lambda: streaming(bus, planar_cfg.ids) or p.poll() is not None, 30, "torque on")
        assert p.poll() is None, p.communicate()
        time.sleep(0.5)  # the window loop is running
        p.send_signal(signal.SIGINT)
        _out, err = p.communicate(timeout=20)
    assert p.returncode == 130, err
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)


def test_unplug_during_a_headless_mirror_gives_one_line_and_exit_2(planar_cfg, serve, tmp_path):
    # a 1 s Bus Watchdog (planar3 has 100 ms): a loaded host's stall must not fire it, or the
    # mirror's re-arm write to the just-unplugged servo reports the loss first (another path)
    hw = tmp_path / "planar3.toml"
    text = (HW / "planar3.toml").read_text()
    assert "watchdog_ms = 100\n" in text
    hw.write_text(text.replace("watchdog_ms = 100\n", "watchdog_ms = 1000\n"))
    bus = sim_for(planar_cfg)
    port = serve(bus)
    with armik_running("mirror", "--hardware", str(hw), "--port", port, "--no-view",
                       "--retries", "3") as p:
        # started = torque on *and* the watchdog armed (it is armed after torque goes on; an
        # unplug in between is reported by the arming write instead: a different message)
        wait_for(lambda: p.poll() is not None or (streaming(bus, planar_cfg.ids) and all(
            bus.servo(i).read_register("Bus Watchdog") == 50 for i in planar_cfg.ids)), 20,
            "torque on and the watchdog armed")
        bus.unplug(2)
        _out, err = p.communicate(timeout=20)
    assert p.returncode == 2
    lines = err.strip().splitlines()
    assert lines[-1].startswith("armik: error: servo 2 (j2) stopped answering (4 cycles in a row")
    # the one line; on a loaded host the retries before the loss are counted at its end
    assert re.search(r"streaming stopped, torque is off on the other servos"
                     r"( \(\d+ more messages?: run with -v to see them\))?$", lines[-1]), lines[-1]
    assert "Traceback" not in err
    assert not bus.servo(1).torque_on and not bus.servo(3).torque_on

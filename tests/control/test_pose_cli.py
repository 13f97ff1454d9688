"""``armik pose``: the posing session's solve from the command line (issue 12, item 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import armik
from armik.cli import main
from armik.control.session import PosingSession
from armik.core.transforms import log_so3
from armik.model.posefile import read_pose


def _fmt(v):
    return ",".join(repr(float(x)) for x in v)


def _run(capsys, *argv):
    status = main(["pose", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_natural_posture_feet_planted_hand_above_the_shoulder(capsys, tmp_path):
    m = armik.load_model("humanoid")
    rest = m.forward(m.rest_pose())
    hand = rest["upper_arm_r"][:3, 3] + np.array([0.1, 0.0, 0.45])
    out_file = tmp_path / "wave.toml"
    status, out, err = _run(capsys, "humanoid", "--pin", f"foot_l={_fmt(rest['foot_l'][:3, 3])}",
                            "--pin", f"foot_r={_fmt(rest['foot_r'][:3, 3])}",
                            "--pin", f"hand_r={_fmt(hand)}", "--json", "-o", str(out_file))
    assert status == 0 and err == ""
    doc = json.loads(out)
    assert doc["model"] == "humanoid" and doc["q_names"] == list(m.q_names)
    assert doc["converged"] is True
    assert [(t["kind"], t["link"]) for t in doc["tasks"]] == [
        ("pin", "foot_l"), ("pin", "foot_r"), ("pin", "hand_r")]
    assert all(t["error"] <= 1e-3 for t in doc["tasks"])
    q = np.array(doc["q"])
    got = m.forward(q)
    np.testing.assert_allclose(got["hand_r"][:3, 3], hand, atol=1e-3)
    for link in ("chest", "pelvis"):
        turn = np.degrees(np.linalg.norm(log_so3(got[link][:3, :3] @ rest[link][:3, :3].T)))
        assert turn <= 10.0, (link, turn)
    # the file holds the same q, and --from starts from it (already there: no motion)
    np.testing.assert_array_equal(read_pose(out_file, m), q)
    status, out, _ = _run(capsys, "humanoid", "--from", str(out_file), "--pin",
                          f"hand_r={_fmt(hand)}", "--json")
    np.testing.assert_allclose(json.loads(out)["q"], q, atol=1e-9)


def test_crouch_feet_planted_pelvis_lower(capsys):
    """``armik pose humanoid`` with both feet pinned and the pelvis pinned 0.15 m lower: every
    pin within 1 mm, and it is the posing session's settled pose."""
    m = armik.load_model("humanoid")
    rest = m.forward(m.rest_pose())
    low = rest["pelvis"][:3, 3] - np.array([0.0, 0.0, 0.15])
    pins = [("foot_l", rest["foot_l"][:3, 3]), ("foot_r", rest["foot_r"][:3, 3]),
            ("pelvis", low)]
    argv = [a for link, p in pins for a in ("--pin", f"{link}={_fmt(p)}")]
    status, out, err = _run(capsys, "humanoid", *argv, "--json")
    assert status == 0 and err == ""
    doc = json.loads(out)
    assert doc["converged"] is True
    assert [t["link"] for t in doc["tasks"]] == ["foot_l", "foot_r", "pelvis"]
    assert all(t["error"] <= 1e-3 for t in doc["tasks"])
    q = np.array(doc["q"])
    got = m.forward(q)
    for link, p in pins:
        assert np.linalg.norm(got[link][:3, 3] - p) <= 1e-3, link
    assert doc["q_names"][:3] == ["pelvis.x", "pelvis.y", "pelvis.z"]
    assert doc["q"][2] == pytest.approx(-0.15, abs=1e-6)
    s = PosingSession(["humanoid"])
    s.pins.extend(armik.Pin(link, (0, 0, 0), p) for link, p in pins)
    s.settle()
    np.testing.assert_array_equal(s.q, q)


def test_the_cli_pose_is_the_sessions_settled_pose(capsys):
    target = (0.2, 0.05, 0.05)
    status, out, _ = _run(capsys, "desk_arm", "--pin", f"end_effector_link={_fmt(target)}",
                          "--aim", "end_effector_link:1,0,0=0,0,-1", "--json")
    assert status == 0
    doc = json.loads(out)
    s = PosingSession(["desk_arm"])
    s.pins.append(armik.Pin("end_effector_link", (0, 0, 0), target))
    res = s.settle([armik.Aim("end_effector_link", (1, 0, 0), (0, 0, -1))])
    assert res.converged and doc["converged"]
    np.testing.assert_array_equal(np.array(doc["q"]), s.q)
    assert doc["tasks"][1]["kind"] == "aim" and doc["tasks"][1]["error"] <= 1e-6
    assert s.undo()  # settling is one undo step
    np.testing.assert_array_equal(s.q, s.model.rest_pose())


def test_orient_flag_and_the_plain_text_output(capsys):
    status, out, _ = _run(capsys, "planar3", "--orient", "tip=0,0,0.5")
    assert status == 0
    assert out.startswith("planar3: converged in ")
    assert "  orient tip: error " in out and "  j1 = " in out
    m = armik.load_model("planar3")
    q = np.array([float(line.split("=")[1]) for line in out.splitlines() if " = " in line])
    np.testing.assert_allclose(log_so3(m.forward(q)["tip"][:3, :3]), [0, 0, 0.5], atol=1e-5)


@pytest.mark.parametrize("argv,match", [
    (["--pin", "tip=1,2"], r"--pin 'tip=1,2': X,Y,Z must be 3 finite numbers"),
    (["--pin", "tip:0,0=1,2,3"], r"x,y,z must be 3 finite numbers"),
    (["--pin", "tip=nan,0,0"], r"X,Y,Z must be 3 finite numbers"),
    (["--pin", "tip"], r"--pin 'tip': write LINK\[:x,y,z\]=X,Y,Z"),
    (["--pin", "tpi=0.1,0,0"], r"unknown link 'tpi' in Pin 0 .*did you mean 'tip'"),
    (["--aim", "tip=1,0,0"], r"--aim 'tip=1,0,0': give the link axis"),
    (["--aim", "tip:0,0,0=1,0,0"], r"Aim axis must be a non-zero direction"),
    (["--orient", "tip:1,2,3=0,0,1"], r"no point for an orientation"),
    ([], r"needs at least one --pin, --orient or --aim"),
    (["--pin", "tip=1e9,0,0"], r"Pin target must be finite, each within"),
])
def test_bad_arguments_are_one_line_and_exit_2(capsys, argv, match):
    status, out, err = _run(capsys, "planar3", *argv)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("armik: error: ")
    import re

    assert re.search(match, err), err


def test_a_bad_pose_file_is_one_line(capsys, tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text('model = "planar3"\n[q]\nj9 = 0.1\n')
    status, _, err = _run(capsys, "planar3", "--from", str(bad), "--pin", "tip=0.5,0.2,0")
    assert status == 2 and "unknown q name 'j9'" in err and "known q names: j1, j2, j3" in err
    bad.write_text('model = "planar2"\n')
    status, _, err = _run(capsys, "planar3", "--from", str(bad), "--pin", "tip=0.5,0.2,0")
    assert status == 2 and "a pose of model 'planar2', not of 'planar3'" in err

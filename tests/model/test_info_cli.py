"""``armik info MODEL``: the printed tree, and bad input as one line with exit status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from armik.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_info_prints_the_tree(capsys):
    assert main(["info", "desk_arm"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("model desk_arm (") and out[0].endswith("7 links, 6 joints, 5 DOF")
    assert out[1] == "link1 (root, box)"
    text = "\n".join(out)
    assert "+- joint1 [revolute axis (0, 0, 1)] [-162, 162] deg, <= 275 deg/s q[0]" in text
    assert "+- gripper [prismatic axis (0, 1, 0)] [-0.01, 0.019] m q[4]" in text
    assert "+- end_effector_joint [fixed] no q" in text
    # depth shows the tree: joint4 hangs three levels below joint1
    j1 = next(line for line in out if "joint1" in line)
    j4 = next(line for line in out if "joint4" in line)
    assert len(j4) - len(j4.lstrip()) == len(j1) - len(j1.lstrip()) + 6


def test_info_ball_and_continuous(capsys):
    assert main(["info", "humanoid"]) == 0
    out = capsys.readouterr().out.splitlines()
    text = "\n".join(out)
    assert "39 DOF" in out[0]
    assert out[1] == "world (root, no geometry)"
    assert out[2] == ("  +- pelvis [free] [-2, 2] x [-2, 2] x [-0.9, 0.5] m, rotation unbounded "
                      "q[0:6]")
    assert "+- shoulder_l [ball] [-30, 170] x [-170, 60] x [-90, 90] deg q[15:18]" in text
    assert out[-1].startswith("q layout (39): pelvis.x [m], pelvis.y [m], pelvis.z [m], "
                              "pelvis.rx [rad], pelvis.ry [rad], pelvis.rz [rad], spine.x [rad], ")
    assert out[-1].endswith(", ankle_roll_r [rad]")
    assert main(["info", "planar3"]) == 0
    assert "+- j1 [continuous axis (0, 0, 1)] continuous" in capsys.readouterr().out


def test_bad_model_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[link]]\nname = "a"\n[[joint]]\nname = "j"\nparent = "a"\nchild = "b"\n')
    out = subprocess.run([sys.executable, "-m", "armik", "info", str(bad)], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"armik: error: {bad}: joint 'j'.child: unknown link 'b'")



def test_a_reader_that_stops_early_gets_no_traceback(tmp_path):
    # `armik info MODEL | head -1` on a model whose tree (~110 kB) cannot fit in the pipe
    # (64 kB): armik is still writing when the reader goes away
    n = 999
    links = "".join(f'[[link]]\nname = "l{i}"\n' for i in range(n + 1))
    joints = "".join(f'[[joint]]\nname = "j{i}"\nkind = "revolute"\nparent = "l{i}"\n'
                     f'child = "l{i + 1}"\norigin = [0.01, 0, 0]\naxis = [0, 0, 1]\n'
                     f'min_deg = -90\nmax_deg = 90\n' for i in range(n))
    chain = tmp_path / "chain.toml"
    chain.write_text(f'name = "chain"\nframe = "parent"\n{links}{joints}')
    proc = subprocess.Popen([sys.executable, "-m", "armik", "info", str(chain)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.read(11)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141, err
    assert first == b"model chain"
    assert err == ""

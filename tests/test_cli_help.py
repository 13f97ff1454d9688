"""`armik ... --help` is written for users: a description, examples that parse, no Sphinx
markup; unknown names say what there is."""

from __future__ import annotations

import argparse
import re
import shlex

import pytest

from armik.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """Every (command path, parser) below ``parser``, nested actions (armik skin ...) too."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name), sub
                yield from _commands(sub, (*path, name))


COMMANDS = dict(_commands(build_parser()))


def test_every_command_is_listed():
    assert {" ".join(c) for c in COMMANDS} == {
        "info", "view", "pose", "ports", "scan", "setup-motors", "calibrate", "mirror", "demo",
        "serve", "render", "replay", "record", "sim", "skin", "skin export", "skin check",
        "skin twist-demo", "teleop"}


@pytest.mark.parametrize("path", [c for c in COMMANDS if c != ("sim",)], ids=" ".join)
def test_help_has_a_description_and_examples_that_parse(path):
    parser = COMMANDS[path]
    text = parser.format_help()
    assert text.startswith(f"usage: armik {' '.join(path)} ")
    assert parser.description and len(parser.description.split()) >= 8, text
    for markup in ("``", ":mod:", ":func:", ":class:", ":meth:"):
        assert markup not in text, f"armik {' '.join(path)} --help shows {markup!r}"
    examples = text.split("\nexamples:\n", 1)[1].splitlines()
    assert examples and all(e.startswith(f"  armik {' '.join(path)}") for e in examples), text
    for example in examples:
        argv = shlex.split(example, comments=True)[1:]
        args = build_parser().parse_args(argv)  # every example is a valid command line
        assert callable(args.func)


def test_armik_sim_help_says_armik_sim(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: armik sim ")
    assert "python3 -m sim" not in out and "``" not in out
    assert "Example: armik sim --hardware desk_arm" in " ".join(out.split())
    assert re.search(r"--hardware FILE\s+hardware file, or a hardware name \(desk_arm,\s+"
                     r"koch_follower,\s+koch_leader,\s+planar3\)", out)


def test_armik_help_lists_examples(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "\nexamples:\n  armik demo\n" in out
    assert "armik COMMAND --help" in out


def test_unknown_model_names_the_built_ins_and_the_other_ways(capsys):
    assert main(["info", "nosuchmodel"]) == 2  # ("nosuch" is close enough to suggest koch)
    err = capsys.readouterr().err
    assert err == ("armik: error: unknown model 'nosuchmodel'; known models: desk_arm, hand, "
                   "humanoid, koch, planar2, planar3, planar10; or give a .toml or .urdf file "
                   "path, or put "
                   f"nosuchmodel.toml in {err.rsplit(' in ', 1)[1].strip()}\n")
    assert err.rstrip().endswith("/models") and "load_model" not in err


def test_unknown_clip_name_lists_the_shipped_clips(capsys, tmp_path):
    assert main(["render", "humanoid_wav", "-o", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armik: error: unknown clip 'humanoid_wav' (did you mean "
                          "'humanoid_wave'?); known clips: desk_arm_pick_place, hand_count, "
                          "humanoid_wave, planar10_snake; or give a .toml file path")
    assert list(tmp_path.iterdir()) == []  # nothing written

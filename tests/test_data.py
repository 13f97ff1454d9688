"""armik.data: shipped files found as package data, the user folder, names -> paths."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import armik
from armik import data
from armik.cli import main
from armik.cli.sim import hardware_names_to_paths
from armik.errors import UnknownNameError
from armik.model.builtin import BUILTIN_NAMES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_names_are_the_files_in_the_package():
    assert data.builtin_names("models") == ("desk_arm", "hand", "humanoid", "koch", "planar2",
                                            "planar3", "planar10")
    assert set(data.builtin_names("models")) == set(BUILTIN_NAMES)
    assert data.builtin_names("hardware") == ("desk_arm", "koch_follower", "koch_leader",
                                              "planar3")
    assert data.builtin_names("clips") == ("desk_arm_pick_place", "hand_count", "humanoid_wave",
                                           "planar10_snake")
    for kind in data.KINDS:
        assert data.builtin_dir(kind) == ROOT / "armik" / "data" / kind  # this checkout's copy
        for name in data.builtin_names(kind):
            assert data.builtin_path(kind, name).is_file()


def test_package_data_globs_cover_every_shipped_file():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    globs = cfg["package-data"]["armik.data"]
    shipped = {p.relative_to(ROOT / "armik" / "data").as_posix()
               for kind in data.KINDS for p in (ROOT / "armik" / "data" / kind).glob("*.toml")}
    covered = {p.relative_to(ROOT / "armik" / "data").as_posix()
               for g in globs for p in (ROOT / "armik" / "data").glob(g)}
    assert shipped and shipped == covered


def test_user_dir_order(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMIK_HOME", str(tmp_path / "home"))
    assert data.user_dir() == tmp_path / "home"
    monkeypatch.delenv("ARMIK_HOME")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert data.user_dir() == tmp_path / "xdg" / "armik"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "h"))
    assert data.user_dir() == tmp_path / "h" / ".config" / "armik"


def test_a_user_file_is_found_by_name_and_shadows_a_shipped_one(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMIK_HOME", str(tmp_path))
    (tmp_path / "models").mkdir()
    src = data.builtin_path("models", "planar3").read_text()
    (tmp_path / "models" / "my_arm.toml").write_text(
        src.replace('name = "planar3"', 'name = "my_arm"', 1))
    assert armik.load_model("my_arm").name == "my_arm"
    assert data.names("models")[0] == "my_arm" and "planar3" in data.names("models")
    # a user copy of planar3 takes the shipped one's place
    (tmp_path / "models" / "planar3.toml").write_text(
        src.replace('name = "planar3"', 'name = "planar3_mine"', 1))
    assert data.resolve("models", "planar3") == tmp_path / "models" / "planar3.toml"
    assert armik.load_model("planar3").name == "planar3_mine"
    # paths are taken as given, never looked up
    assert data.resolve("models", "sub/planar3") == Path("sub/planar3")
    assert data.resolve("models", "planar3.toml") == Path("planar3.toml")


def test_unknown_names_list_what_there_is(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMIK_HOME", str(tmp_path))
    with pytest.raises(UnknownNameError, match=(
            r"^unknown clip 'hand_cont' \(did you mean 'hand_count'\?\); known clips: "
            r"desk_arm_pick_place, hand_count, humanoid_wave, planar10_snake; or give a \.toml "
            rf"file path, or put hand_cont\.toml in {tmp_path}/clips$")):
        data.resolve("clips", "hand_cont")


def test_calibration_of_a_shipped_file_goes_to_the_user_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMIK_HOME", str(tmp_path))
    shipped = data.builtin_path("hardware", "desk_arm")
    assert data.calibration_file(shipped) == tmp_path / "hardware" / "desk_arm.calibration.toml"
    own = tmp_path / "arms" / "x.toml"
    assert data.calibration_file(own) == tmp_path / "arms" / "x.calibration.toml"
    # the calibration file of a shipped hardware file is no hardware name of its own
    (tmp_path / "hardware").mkdir()
    (tmp_path / "hardware" / "desk_arm.calibration.toml").write_text("")
    assert data.names("hardware") == ("desk_arm", "koch_follower", "koch_leader", "planar3")


def test_sim_gets_a_path_for_a_hardware_name(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMIK_HOME", str(tmp_path))
    desk = str(data.builtin_path("hardware", "desk_arm"))
    assert hardware_names_to_paths(["--hardware", "desk_arm", "--baud", "57600"]) == \
        ["--hardware", desk, "--baud", "57600"]
    assert hardware_names_to_paths(["--hardware=planar3"]) == \
        ["--hardware=" + str(data.builtin_path("hardware", "planar3"))]
    assert hardware_names_to_paths(["--hardware", "my/arm.toml"]) == ["--hardware", "my/arm.toml"]
    with pytest.raises(UnknownNameError, match=r"^unknown hardware file 'desk'"):
        hardware_names_to_paths(["--hardware", "desk"])


def test_armik_sim_unknown_hardware_name_is_one_line(capsys):
    assert main(["sim", "--hardware", "desk_ram"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armik: error: unknown hardware file 'desk_ram' (did you mean "
                          "'desk_arm'?)") and err.count("\n") == 1

"""Skins from files everywhere (issue 13 item 8): a model file's ``[skin]`` table,
``armik view --skin/--weights`` and ``armik render`` drawing the skin."""

from __future__ import annotations

import numpy as np
import pytest

import armik
from armik import data
from armik.cli import main
from armik.errors import ConfigError
from armik.skin.choose import model_skin_files, skin_for


@pytest.fixture
def arm_files(tmp_path, capsys):
    """desk_arm's model file copied into tmp/models/, its generated skin exported into
    tmp/models/meshes/ (OBJ + weights)."""
    models = tmp_path / "models"
    (models / "meshes").mkdir(parents=True)
    assert main(["skin", "export", "desk_arm", str(models / "meshes" / "arm.obj")]) == 0
    capsys.readouterr()
    text = data.resolve("models", "desk_arm").read_text()
    return models, text


def _model_file(models, text, skin_table):
    path = models / "arm.toml"
    path.write_text(text + "\n" + skin_table)
    return path


def _vertex_lines(path):
    return sum(1 for line in path.read_text().splitlines() if line.startswith("v "))


def test_skin_table_paths_are_relative_to_the_model_file(arm_files):
    models, text = arm_files
    path = _model_file(models, text,
                       '[skin]\nmesh = "meshes/arm.obj"\nweights = "meshes/arm.json"\n')
    model = armik.load_model(path)
    mesh, weights = model_skin_files(model)
    assert mesh == str(models / "meshes" / "arm.obj")
    assert weights == str(models / "meshes" / "arm.json")
    skin = skin_for(model)
    assert skin is not None and skin.n_vertices == _vertex_lines(models / "meshes" / "arm.obj")
    assert skin.bones  # weights from the file name the model's links
    assert set(skin.bones) <= set(model.link_names)
    # the weights file names its mesh: weights alone are enough
    path.write_text(text + '\n[skin]\nweights = "meshes/arm.json"\n')
    assert skin_for(armik.load_model(path)).n_vertices == skin.n_vertices


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("[skin]\n", r"arm\.toml: skin: the \[skin\] table names no file"),
        ("[skin]\nmesh = 3\n", r"arm\.toml: skin\.mesh: "),
        ('[skin]\nmesh = "a.obj"\ncolour = "red"\n', r"arm\.toml: skin.*colour"),
        ('[skin]\nmesh = "missing.obj"\n', r"missing\.obj: cannot read mesh"),
    ],
)
def test_bad_skin_tables_are_one_line_errors(arm_files, table, message):
    models, text = arm_files
    path = _model_file(models, text, table)
    with pytest.raises(ConfigError, match=message) as err:
        skin_for(armik.load_model(path))
    assert "\n" not in str(err.value)


def test_view_refuses_a_bad_skin_before_opening_a_window(arm_files, capsys):
    models, text = arm_files
    path = _model_file(models, text, '[skin]\nmesh = "missing.obj"\n')
    assert main(["view", str(path), "--max-frames", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "missing.obj: cannot read mesh" in err
    assert main(["view", "hand", "--skin", str(models / "nope.obj"), "--max-frames", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.obj: cannot read mesh" in err
    assert main(["view", "hand", "--weights", str(models / "meshes" / "arm.json"),
                 "--max-frames", "1"]) == 2  # desk_arm's weights name links the hand lacks
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "arm.json" in err


def test_view_skin_options_give_the_first_model_that_skin(arm_files, tmp_path):
    from armik.cli.view import default_extensions, file_skins

    models, _ = arm_files
    names = list(armik.builtin_names())
    shown = names.index("desk_arm")
    loaded: list[object] = list(names)
    skins = file_skins(loaded, shown, str(models / "meshes" / "arm.obj"),
                       str(models / "meshes" / "arm.json"))
    assert not isinstance(loaded[shown], str)  # loaded, to build the skin against
    ext = default_extensions(str(tmp_path), skins)[-1]
    mesh = ext.mesh_for(loaded[shown])
    assert mesh is not None
    assert mesh.skin.n_vertices == _vertex_lines(models / "meshes" / "arm.obj")
    assert ext.mesh_for(armik.load_model("planar3")) is None  # the others as before


def _frames(tmp_path, tag, *args):
    out = tmp_path / tag
    assert main(["render", *args, "--frames", str(out), "--max-seconds", "0.05"]) == 0
    from armik.viewer.capture import load_png

    return [load_png(p) for p in sorted(out.glob("*.png"))]


def test_render_draws_the_skin(arm_files, tmp_path, capsys):
    models, _ = arm_files
    hand = _frames(tmp_path, "hand", "hand_count")
    bare = _frames(tmp_path, "bare", "hand_count", "--no-skin")
    assert len(hand) == len(bare) >= 1
    changed = np.abs(hand[0].astype(int) - bare[0]).max(axis=2) > 30
    assert changed.sum() > 1500  # the built-in skin, not the primitives
    arm = _frames(tmp_path, "arm", "desk_arm_pick_place", "--skin",
                  str(models / "meshes" / "arm.obj"))
    arm_bare = _frames(tmp_path, "arm_bare", "desk_arm_pick_place")
    changed = np.abs(arm[0].astype(int) - arm_bare[0]).max(axis=2) > 30
    assert changed.sum() > 500  # --skin on a model without a skin of its own
    capsys.readouterr()
    assert main(["render", "hand_count", "--frames", str(tmp_path / "x"), "--skin",
                 str(models / "nope.obj")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.obj: cannot read mesh" in err
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())

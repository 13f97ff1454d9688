"""``armik render``: frame plans, refusals, and real MP4 / PNG output checked by decoding."""

from __future__ import annotations

import io
import re
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from armik import data
from armik.anim.sampler import ClipSampler
from armik.cli import main
from armik.cli.anim import SIZE, Progress, clip_camera, plan_frames, render_clip
from armik.errors import ArmikError
from armik.model import load_model
from armik.model.clipfile import load_clip, save_clip

SNAKE = data.builtin_path("clips", "planar10_snake")
ROOT = Path(__file__).resolve().parents[2]


def test_plan_counts_frames_and_spans_the_clip():
    p = plan_frames(0.0, 8.0)
    assert len(p.times) == 240 and p.seconds == 8.0
    assert p.times[0] == 0.0 and p.times[-1] == 8.0
    p = plan_frames(1.0, 13.0, speed=2.0)
    assert len(p.times) == 180 and p.times[0] == 1.0 and p.times[-1] == 13.0
    p = plan_frames(0.0, 13.0, max_seconds=2.5)
    assert len(p.times) == 75 and p.times[-1] == 2.5
    p = plan_frames(0.0, 10.0)
    assert len(p.times) == 300  # exactly 10 s is allowed
    still = plan_frames(2.0, 2.0)
    assert len(still.times) == 30 and np.all(still.times == 2.0)


def test_plan_refuses_long_clips_and_bad_options():
    with pytest.raises(ArmikError, match=r"lasts 12\.00 s, longer than the 10 s a video may "
                                         r"last; pass --speed 1\.2 to fit it, or --max-seconds 10"):
        plan_frames(0.0, 12.0, name="c")
    with pytest.raises(ArmikError, match=r"lasts 30\.00 s"):
        plan_frames(0.0, 30.0, speed=2.0)
    with pytest.raises(ArmikError, match=r"--speed -1\.0 must be a positive number"):
        plan_frames(0.0, 1.0, speed=-1.0)
    with pytest.raises(ArmikError, match=r"--max-seconds 11\.0 must be in \(0, 10\]"):
        plan_frames(0.0, 20.0, max_seconds=11.0)


def test_progress_bar_lines_when_not_a_terminal():
    out = io.StringIO()
    bar = Progress(50, "render x", out)
    for k in range(1, 51):
        bar.update(k)
    lines = out.getvalue().splitlines()
    assert len(lines) == 11  # the first frame, then one line per tenth
    assert lines[0].startswith("render x [" + "." * 30 + "] 1/50 frames")
    assert lines[-1].startswith("render x [" + "#" * 30 + "] 50/50 frames")


def test_cli_refuses_a_too_long_clip_before_rendering(tmp_path, capsys):
    clip = load_clip(SNAKE).retimed(2.0)  # 16 s
    path = save_clip(clip, tmp_path / "long.toml")
    out = tmp_path / "long.mp4"
    assert main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"armik: error: {path} lasts 16.00 s, longer than the 10 s a video may last; "
                   "pass --speed 1.6 to fit it, or --max-seconds 10 to cut it"]
    assert not out.exists()


def _decode(path: Path) -> list[np.ndarray]:
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    assert tuple(meta["size"]) == SIZE
    w, h = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen]


def test_render_writes_an_mp4_whose_first_frame_is_the_first_key(tmp_path):
    from armik.viewer.offscreen import OffscreenRenderer

    out = tmp_path / "snake.mp4"
    frames_dir = tmp_path / "frames"
    err = io.StringIO()
    plan = render_clip(SNAKE, out, frames_dir, max_seconds=1.0, progress=err)
    assert len(plan.times) == 30
    assert imageio_ffmpeg.count_frames_and_secs(str(out)) == (30, 1.0)
    frames = _decode(out)
    assert len(frames) == 30 and frames[0].shape == (540, 960, 3)
    assert sorted(p.name for p in frames_dir.iterdir())[:2] == ["frame_00000.png",
                                                                 "frame_00001.png"]
    assert len(list(frames_dir.iterdir())) == 30
    assert "30/30 frames" in err.getvalue()
    assert not list(tmp_path.glob(".*partial*"))  # the temp file was renamed

    clip = load_clip(SNAKE)
    model = load_model(clip.model)
    sampler = ClipSampler(clip)
    with OffscreenRenderer(SIZE) as r:
        cam = clip_camera(model, sampler, plan.times)
        # a video leaves the skeleton lines out (bones=False)
        want = r.render(model, np.array(clip.keys[0].q), cam, bones=False).astype(np.int16)
        later = r.render(model, sampler.pose(plan.times[27]), cam, bones=False).astype(np.int16)
    first = frames[0].astype(np.int16)

    def far(a, b):
        """4x4 blocks whose mean colour differs by more than 20 levels: yuv420p halves the
        colour resolution and H.264 blurs edges, but neither moves a 4x4 block's mean much."""
        d = (a - b).reshape(135, 4, 240, 4, 3).mean(axis=(1, 3))
        return int((np.abs(d).max(axis=2) > 20).sum())

    assert np.abs(first - want).mean() < 4.0  # colour-range rounding and compression only
    assert far(first, want) < 20, far(first, want)
    # ... and the comparison can fail: the pose 0.93 s later (frame 27) differs from frame 0
    assert far(first, later) > 100
    assert far(frames[27].astype(np.int16), later) < 20


def test_orbit_turns_the_camera_and_the_first_frame_is_unchanged(tmp_path):
    from armik.viewer.capture import load_png

    still, orbit = tmp_path / "still", tmp_path / "orbit"
    render_clip(SNAKE, None, still, max_seconds=0.5, progress=io.StringIO())
    render_clip(SNAKE, None, orbit, max_seconds=0.5, orbit=True, progress=io.StringIO())
    a0, b0 = (load_png(d / "frame_00000.png").astype(int) for d in (still, orbit))
    a1, b1 = (load_png(d / "frame_00014.png").astype(int) for d in (still, orbit))
    assert np.abs(a0 - b0).max() <= 2  # orbit starts from the same view
    moved = (np.abs(a1 - b1).max(axis=2) > 30).sum()
    assert moved > 2000  # 14 frames at 18 deg/s = 8.4 deg: the whole floor grid has shifted


@pytest.mark.parametrize("name", ["desk_arm_pick_place", "hand_count", "humanoid_wave"])
def test_every_shipped_clip_renders(tmp_path, name):
    out = tmp_path / f"{name}.mp4"
    plan = render_clip(data.builtin_path("clips", name), out, max_seconds=0.2,
                       progress=io.StringIO())
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == len(plan.times) == 6
    frame = _decode(out)[0]
    assert frame.std() > 10  # not a blank image: the model and floor are drawn


def test_render_a_clip_for_a_model_file(tmp_path, capsys):
    from armik.model.clipfile import empty_clip

    src = data.builtin_path("models", "planar3").read_text()
    mfile = tmp_path / "arm.toml"
    mfile.write_text(src.replace('name = "planar3"', 'name = "my_arm"', 1))
    model = load_model(mfile)
    assert model.name == "my_arm"
    clip = empty_clip(model).with_key(0.0, model.rest_pose()).with_key(0.5, [0.5, 0.2, 0.1])
    path = save_clip(clip, tmp_path / "c.toml")
    assert main(["render", str(path), "-o", str(tmp_path / "a.mp4")]) == 2
    assert "unknown model 'my_arm'" in capsys.readouterr().err
    assert main(["render", str(path), "-o", str(tmp_path / "a.mp4"), "--model", str(mfile)]) == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "a.mp4"))[0] == 15


def test_render_on_a_full_disk_is_one_error_line_no_file_and_the_old_one_kept(tmp_path, capsys):
    from tests.helpers.smalldisk import small_disk

    with small_disk(tmp_path) as disk:
        out = disk / "snake.mp4"
        out.write_bytes(b"last week's video")
        status = main(["render", str(SNAKE), "-o", str(out), "--max-seconds", "2"])
        assert out.read_bytes() == b"last week's video"
        assert [p.name for p in disk.iterdir()] == ["snake.mp4"]  # no temp file either
    captured = capsys.readouterr()
    errors = [ln for ln in captured.err.splitlines() if not ln.startswith("render ")]
    assert status == 2 and "wrote" not in captured.out
    assert len(errors) == 1 and errors[0].startswith(f"armik: error: cannot write {out}: ffmpeg")


def _render_until_it_runs(tmp_path: Path, out: Path, *extra: str, fraction: float = 0.0):
    """A background ``armik render`` of the 8 s snake clip (240 frames; ``extra`` arguments
    may shorten it), returned once a progress line shows at least ``fraction`` of the frames
    were sent to the encoder (0: the first line)."""
    import os
    import select
    import subprocess
    import sys
    import time

    env = dict(os.environ, SDL_VIDEODRIVER="offscreen", PYOPENGL_PLATFORM="egl",
               SDL_AUDIODRIVER="dummy", PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "armik", "render", str(SNAKE), "-o", str(out),
                             *extra],
                            cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    seen = ""
    while time.monotonic() < deadline and proc.poll() is None:
        if select.select([proc.stderr], [], [], 1.0)[0]:
            line = proc.stderr.readline()
            seen += line
            done = re.search(r" (\d+)/(\d+) frames", line)
            if done and int(done.group(1)) >= fraction * int(done.group(2)):
                break
    assert "frames" in seen and proc.poll() is None, (seen, proc.poll())
    return proc, seen


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_render_stops_on_a_signal_leaving_no_file(tmp_path, signame):
    import signal

    out = tmp_path / "snake.mp4"
    out.write_bytes(b"old")
    proc, first = _render_until_it_runs(tmp_path, out)
    try:
        proc.send_signal(getattr(signal, signame))
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    lines = [first.strip(), *stderr.strip().splitlines()]
    assert proc.returncode == 130, f"exit {proc.returncode}:\n" + "\n".join(lines)
    assert [ln for ln in lines if not ln.startswith("render ")] == ["armik: interrupted"]
    assert "wrote" not in stdout
    assert out.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["snake.mp4"]


def _red(frame: np.ndarray) -> np.ndarray:
    f = frame.astype(int)
    return (f[..., 0] > 150) & (f[..., 1] < 110) & (f[..., 2] < 100)


def test_render_draws_the_clips_props_where_the_clip_puts_them(tmp_path):
    """The pick-and-place block is in the video, where the clip puts it: the pixels that a
    render with the props has and one without lacks are red, around the block's projection."""
    from armik.viewer.capture import load_png
    from armik.viewer.offscreen import OffscreenRenderer
    from armik.viewer.props import clip_props

    pick = data.builtin_path("clips", "desk_arm_pick_place")
    plan = render_clip(pick, None, tmp_path / "with", max_seconds=0.1, progress=io.StringIO())
    video = load_png(tmp_path / "with" / "frame_00000.png")
    clip = load_clip(pick)
    model = load_model(clip.model)
    sampler = ClipSampler(clip)
    props = clip_props(model, clip)
    cam = clip_camera(model, sampler, plan.times, props=props, view=clip.camera)
    q = sampler.pose(0.0)
    with OffscreenRenderer(SIZE) as r:
        shown = r.render(model, q, cam, props=props, t=0.0, bones=False)
        bare = r.render(model, q, cam, bones=False)
    assert np.abs(video.astype(int) - shown.astype(int)).max() <= 2  # what render writes
    new = np.abs(shown.astype(int) - bare.astype(int)).max(axis=2) > 40
    assert new.sum() > 1500, new.sum()  # a 3 x 3 x 5 cm block, near the camera
    assert _red(shown)[new].mean() > 0.6  # mostly the block's red (the rest: its shadow)
    x, y, _ = cam.project(np.array(clip.props[0].xyz), SIZE)  # the block's centre [px]
    ys, xs = np.nonzero(new & _red(shown))
    assert abs(xs.mean() - x) < 25 and abs(ys.mean() - y) < 25, (xs.mean(), ys.mean(), x, y)


def test_title_card_then_caption_band():
    from armik.viewer.caption import FADE_S, Caption
    from armik.viewer.window import offscreen_driver, quiet_pygame_environment

    quiet_pygame_environment()
    with offscreen_driver():
        cap = Caption("Pick and place", SIZE, card_s=1.5)
    grey = np.full((SIZE[1], SIZE[0], 3), 100, np.uint8)
    card = cap.apply(grey, 0.0).astype(int)
    mid = card[200:340, 200:760]
    assert (mid.min(axis=2) > 230).sum() > 1500  # big white letters in the middle ...
    letters = np.nonzero(card.min(axis=2) > 230)
    box = card[letters[0].min():letters[0].max() + 1, letters[1].min():letters[1].max() + 1]
    assert 0.1 < (box.min(axis=2) > 230).mean() < 0.6  # ... letters, not a white box
    assert (box.max(axis=2) < 60).mean() > 0.3  # the darkened frame shows between them
    assert abs(card[5, 5, 0] - 45) <= 1  # the frame behind the card is darkened
    assert cap.card_weight(1.5) == 1.0 and cap.card_weight(1.5 + FADE_S) == 0.0
    later = cap.apply(grey, 3.0).astype(int)
    assert np.array_equal(later[:400], grey[:400].astype(int))  # the picture is left alone ...
    band = later[470:]
    assert (band.max(axis=2) < 100).sum() > 10000  # ... above a darker band at the bottom
    assert (band.min(axis=2) > 200).sum() > 300  # with the caption's letters in it
    assert (band.min(axis=2) > 200).mean() < 0.15  # (letters: most of the band stays dark)
    assert np.array_equal(cap.apply(grey, 3.0), later.astype(np.uint8))  # deterministic


def test_cli_title_is_checked(tmp_path, capsys):
    out = tmp_path / "t.mp4"
    assert main(["render", "hand_count", "-o", str(out), "--title", "  "]) == 2
    assert capsys.readouterr().err.strip() == (
        "armik: error: --title must be 1..120 characters of text")
    assert not out.exists()


@pytest.mark.parametrize("fraction", [0.5, 1.0], ids=["half the frames", "every frame sent"])
def test_sigterm_while_encoding_or_finishing_leaves_no_file(tmp_path, fraction):
    """SIGTERM half-way through, and once every frame is sent (the window closes and ffmpeg
    finishes the file): exit 130, one line, no file (ffmpeg is stopped, its temporary file
    removed) and the old one kept."""
    import signal

    out = tmp_path / "snake.mp4"
    out.write_bytes(b"old")
    proc, seen = _render_until_it_runs(tmp_path, out, "--max-seconds", "1", fraction=fraction)
    try:
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    lines = [*seen.strip().splitlines(), *stderr.strip().splitlines()]
    if proc.returncode == 0:  # ffmpeg and the rename beat the signal: then the file is whole
        assert fraction == 1.0 and "wrote 30 frames" in stdout, (stdout, lines)
        assert out.read_bytes()[4:8] == b"ftyp"
    else:
        assert proc.returncode == 130, f"exit {proc.returncode}:\n" + "\n".join(lines)
        assert [ln for ln in lines if not ln.startswith("render ")] == ["armik: interrupted"]
        assert "wrote" not in stdout
        # the old file, or (the signal came after the rename) the whole new one: never a part
        kept = out.read_bytes()
        assert kept == b"old" or (fraction == 1.0 and kept[4:8] == b"ftyp"), kept[:16]
    assert [p.name for p in tmp_path.iterdir()] == ["snake.mp4"]

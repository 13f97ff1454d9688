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
        want = r.render(model, np.array(clip.keys[0].q), cam).astype(np.int16)
        later = r.render(model, sampler.pose(plan.times[27]), cam).astype(np.int16)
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
    assert proc.returncode == 130, (proc.returncode, lines)
    assert [ln for ln in lines if not ln.startswith("render ")] == ["armik: interrupted"]
    assert "wrote" not in stdout
    assert out.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["snake.mp4"]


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
        assert proc.returncode == 130, (proc.returncode, lines)
        assert [ln for ln in lines if not ln.startswith("render ")] == ["armik: interrupted"]
        assert "wrote" not in stdout and out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["snake.mp4"]

"""MP4 writing, frame resampling, and F9 window recording (fed frames as the app feeds them)."""

from __future__ import annotations

import os
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

import armik
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext
from armik.viewer.input import Action
from armik.viewer.video import FrameResampler, RecordingExtension, VideoWriter


def _frame(value, size=(64, 48)):
    return np.full((size[1], size[0], 3), value, dtype=np.uint8)


def test_resampler_repeats_and_drops_frames_by_timestamp():
    r = FrameResampler(30)
    assert r.push(5.0) == 1  # the first frame starts the stream
    assert r.push(5.01) == 0  # window faster than 30 fps: dropped
    assert r.push(5.034) == 1
    assert r.push(5.2) == 5  # a stall: repeated up to frame 6 (t = 5.2 s)
    assert r.emitted == 7 and r.seconds == pytest.approx(7 / 30)


def test_video_writer_round_trip(tmp_path):
    out = tmp_path / "v.mp4"
    with VideoWriter(out, (64, 48), fps=30) as w:
        for k in range(15):
            w.write(_frame(10 * k))
    assert imageio_ffmpeg.count_frames_and_secs(str(out)) == (15, 0.5)
    gen = imageio_ffmpeg.read_frames(str(out))
    assert tuple(next(gen)["size"]) == (64, 48)
    means = [np.frombuffer(f, np.uint8).mean() for f in gen]
    np.testing.assert_allclose(means, [10 * k for k in range(15)], atol=3.0)
    with VideoWriter(out, (64, 48)) as w, pytest.raises(ValueError, match=r"shape \(10, 10, 3\)"):
        w.write(np.zeros((10, 10, 3), np.uint8))


def test_interrupted_export_leaves_no_file(tmp_path):
    out = tmp_path / "v.mp4"
    with pytest.raises(KeyboardInterrupt), VideoWriter(out, (64, 48)) as w:
        w.write(_frame(0))
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_while_ffmpeg_finishes_stops_it_and_leaves_no_file(tmp_path):
    """A Ctrl-C or SIGTERM after the last frame, while ffmpeg writes the trailer: ffmpeg (in
    its own session, so the signal never reached it) is stopped, its temporary file removed."""
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    w = VideoWriter(out, (64, 48))
    with pytest.raises(KeyboardInterrupt):
        with w:
            for k in range(5):
                w.write(_frame(10 * k))
            proc = w._proc
            real_wait = proc.wait

            def interrupted_wait(timeout=None):
                proc.wait = real_wait
                raise KeyboardInterrupt

            proc.wait = interrupted_wait
    assert proc.poll() is not None  # killed and reaped, not left encoding
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    assert out.read_bytes() == b"old"


def test_an_interrupt_after_ffmpeg_finished_and_before_the_rename_leaves_no_file(tmp_path):
    """A signal in the instants between ffmpeg's exit and the rename (here: as its log is
    closed) removes the finished temporary file and keeps the old one: render beside two CPU
    hogs once left ``.v.<hex>.partial.mp4`` beside its target."""
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    w = VideoWriter(out, (64, 48))

    class Log:
        def __init__(self, real):
            self.real, self.closes = real, 0

        def close(self):
            self.closes += 1
            if self.closes == 1:
                raise KeyboardInterrupt
            self.real.close()

        def __getattr__(self, name):
            return getattr(self.real, name)

    with pytest.raises(KeyboardInterrupt):
        with w:
            for k in range(5):
                w.write(_frame(10 * k))
            log = w._log = Log(w._log)
    assert log.closes == 2 and log.real.closed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    assert out.read_bytes() == b"old"


def test_video_writer_refuses_odd_sizes_and_missing_folders(tmp_path):
    with pytest.raises(armik.ArmikError, match="must be even"), VideoWriter(tmp_path / "a.mp4",
                                                                            (63, 48)):
        pass
    with pytest.raises(armik.ArmikError, match=r"folder .*nope does not exist"), VideoWriter(
            tmp_path / "nope" / "a.mp4", (64, 48)):
        pass


def test_f9_records_what_the_window_shows(tmp_path):
    class _S:
        model = armik.load_model("planar2")

    ctx = ViewerContext(session=_S(), camera=Camera(), frame_size=(65, 48))  # odd: cropped
    rec = RecordingExtension(tmp_path)
    assert rec.on_action(Action.SCREENSHOT, ctx) is False
    assert rec.on_action(Action.TOGGLE_RECORDING, ctx) is True
    assert rec.recording and ctx.capture_frames
    for k in range(40):  # 40 frames at 60 fps = 0.667 s -> 20 frames at 30 fps
        ctx.time = 3.0 + k / 60
        rec.frame_rendered(ctx, _frame(k * 5, (65, 48)))
    assert rec.hud_lines(ctx) == ["REC 0.7 s (F9 stops)"]
    rec.on_action(Action.TOGGLE_RECORDING, ctx)
    assert not rec.recording and not ctx.capture_frames
    path = rec.last_path
    assert path.parent == tmp_path and path.name.startswith("armik_planar2_")
    assert imageio_ffmpeg.count_frames_and_secs(str(path)) == (20, pytest.approx(0.667, abs=0.01))
    assert "saved" in ctx.active_messages()[-1]


def _noise(n, size=(64, 48), seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8) for _ in range(n)]


def test_a_full_disk_is_one_line_no_video_and_the_old_one_kept(tmp_path):
    from tests.helpers.smalldisk import small_disk

    with small_disk(tmp_path) as disk:
        out = disk / "v.mp4"
        out.write_bytes(b"the old video")
        with pytest.raises(armik.ArmikError) as info:  # ~140 kB of noise into 64 kB
            with VideoWriter(out, (64, 48)) as w:
                for f in _noise(60):
                    w.write(f)
        msg = str(info.value)
        assert out.read_bytes() == b"the old video"
        assert [p.name for p in disk.iterdir()] == ["v.mp4"]  # no temp file left
    assert msg.startswith(f"cannot write {out}: ffmpeg ") and "\n" not in msg, msg


def test_an_ffmpeg_that_dies_midway_is_one_line_and_leaves_no_file(tmp_path):
    out = tmp_path / "v.mp4"
    w = VideoWriter(out, (64, 48)).__enter__()
    w.write(_noise(1)[0])
    w._proc.kill()  # ffmpeg gone: the next frames cannot be written
    w._proc.wait()
    with pytest.raises(armik.ArmikError, match=r"v\.mp4: ffmpeg was stopped by signal SIGKILL$"):
        for f in _noise(200):  # the pipe buffer fills, then the write fails
            w.write(f)
    w.__exit__(armik.ArmikError, None, None)
    assert list(tmp_path.iterdir()) == []


def test_a_replaced_video_keeps_its_mode_and_ffmpeg_gets_no_terminal(tmp_path):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    out.chmod(0o644)
    with VideoWriter(out, (64, 48)) as w:
        assert w._proc.stdin is not None  # frames go through a pipe, never the user's stdin
        assert os.getpgid(w._proc.pid) != os.getpgid(0)  # a Ctrl-C reaches armik, not ffmpeg
        cmd = w._proc.args
        for f in _noise(3):
            w.write(f)
    assert Path(cmd[-1]).is_absolute() and Path(cmd[-1]).parent == tmp_path
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 3
    assert out.stat().st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


def test_f9_names_files_from_the_model_name_inside_the_folder(tmp_path):
    class _Model:
        name = "a/../../../../tmp/x"

    class _S:
        model = _Model()

    (tmp_path / "shots").mkdir()
    ctx = ViewerContext(session=_S(), camera=Camera(), frame_size=(64, 48))
    rec = RecordingExtension(tmp_path / "shots")
    rec.on_action(Action.TOGGLE_RECORDING, ctx)
    for k in range(4):
        ctx.time = k / 30
        rec.frame_rendered(ctx, _frame(k * 40))
    rec.on_action(Action.TOGGLE_RECORDING, ctx)
    assert rec.last_path.parent == tmp_path / "shots"
    assert rec.last_path.name.startswith("armik_a_.._.._.._.._tmp_x_")
    assert [p.parent for p in tmp_path.rglob("*.mp4")] == [tmp_path / "shots"]


def test_f9_on_a_full_disk_says_so_and_keeps_nothing(tmp_path):
    from tests.helpers.smalldisk import small_disk

    class _S:
        model = armik.load_model("planar2")

    with small_disk(tmp_path) as disk:
        ctx = ViewerContext(session=_S(), camera=Camera(), frame_size=(160, 120))
        rec = RecordingExtension(disk)
        rec.on_action(Action.TOGGLE_RECORDING, ctx)
        frames = _noise(90, (160, 120))  # ~3 s of noise: far more than 64 kB of H.264
        for k, f in enumerate(frames):
            ctx.time = k / 30
            rec.frame_rendered(ctx, f)
            if not rec.recording:
                break
        if rec.recording:  # ffmpeg may hold it all until the end: then stop() finds out
            rec.on_action(Action.TOGGLE_RECORDING, ctx)
        assert not rec.recording and not ctx.capture_frames and rec.last_path is None
        said = ctx.active_messages()[-1]
        assert said.startswith(("recording stopped: cannot write ",
                                "recording not saved: cannot write ")), said
        assert list(disk.iterdir()) == []

"""Video output: H.264 MP4 files (imageio-ffmpeg), PNG frame folders, and F9 window recording.

* :class:`VideoWriter` -- a context manager writing (H, W, 3) uint8 frames to an MP4 at a fixed
  frame rate (H.264 yuv420p, the size kept exactly). ffmpeg writes to a temporary file next to
  the target, renamed only once ffmpeg has exited 0: an interrupted export or a full disk never
  leaves a broken video under the requested name.
* :class:`PngFrames` -- the same interface, one ``frame_00000.png`` per frame in a folder.
* :class:`FrameResampler` -- turns frames arriving at the window's irregular rate into a fixed
  frame rate (repeating or dropping frames by their timestamps). Pure.
* :class:`RecordingExtension` -- the viewer extension behind F9: start/stop recording what the
  window shows to ``armik_<model>_<time>.mp4``.
"""

from __future__ import annotations

import contextlib
import re
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from armik.errors import ArmikError, OutputError
from armik.model.files import AtomicTarget, file_component
from armik.viewer.extension import BaseExtension, ViewerContext
from armik.viewer.input import Action

FPS = 30


class VideoWriter:
    """Write frames of ``size`` (w, h) [px] to the MP4 ``path`` at ``fps``.

    ffmpeg (the binary imageio-ffmpeg ships) encodes to a temporary file beside ``path``, in its
    own process group (a Ctrl-C reaches armik, which then stops it) with its stderr kept. Only
    when ffmpeg exits 0, trailer written, is the file renamed to ``path`` (keeping the mode of a
    file it replaces). A failure -- a full disk, ffmpeg dying -- is one :class:`OutputError`
    line naming ``path``; an interrupt or an error leaves no file under ``path`` and an old one
    untouched.
    """

    #: How long ffmpeg may take to finish the file once the last frame is sent [s].
    FINISH_TIMEOUT_S = 120.0
    #: libx264's speed preset: veryfast took 43 % less ffmpeg CPU than the default (medium)
    #: on humanoid_wave (1.75 s vs 3.05 s for 234 frames) for a file 3 % smaller at the same
    #: CRF; ultrafast saved a little more CPU but made the file 3.7x larger.
    PRESET: str | None = "veryfast"

    def __init__(
        self,
        path: str | Path,
        size: tuple[int, int] = (960, 540),
        fps: int = FPS,
        quality: float = 7.0,
    ) -> None:
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        self.fps = int(fps)
        self.quality = quality
        self.frames = 0
        self._proc: subprocess.Popen[bytes] | None = None
        self._log: Any = None
        self._target = AtomicTarget(self.path)

    def command(self, exe: str, output: Path) -> list[str]:
        """The ffmpeg command line: raw RGB frames on stdin, H.264 yuv420p MP4 to ``output``."""
        w, h = self.size
        crf = int((1.0 - self.quality / 10.0) * 51)  # quality 0..10 as imageio-ffmpeg maps it
        return [exe, "-hide_banner", "-loglevel", "error", "-y",
                "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}", "-pix_fmt", "rgb24",
                "-r", str(self.fps), "-i", "-", "-an",
                "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(crf),
                *(["-preset", self.PRESET] if self.PRESET else []),
                "-movflags", "+faststart", str(output)]

    def __enter__(self) -> VideoWriter:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise ArmikError(
                "video export needs imageio-ffmpeg (part of armik's dependencies); reinstall "
                "armik, or install it with `python3 -m pip install imageio-ffmpeg`"
            ) from None
        w, h = self.size
        if w % 2 or h % 2:
            raise ArmikError(f"video size {w}x{h} must be even in both directions for H.264")
        if not self.path.parent.is_dir():
            raise ArmikError(
                f"cannot write video {self.path}: folder {self.path.parent} does not exist"
            )
        exe = imageio_ffmpeg.get_ffmpeg_exe()
        tmp = self._target.begin()
        self._log = tempfile.TemporaryFile()
        try:
            self._proc = subprocess.Popen(
                self.command(exe, tmp), stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                stderr=self._log, start_new_session=True,
            )
        except OSError as err:
            self._log.close()
            self._target.discard()
            raise ArmikError(f"cannot start ffmpeg ({exe}): {err.strerror}") from None
        return self

    def write(self, frame: np.ndarray) -> None:
        """Append one (h, w, 3) uint8 frame, top row first."""
        w, h = self.size
        if frame.shape != (h, w, 3):
            raise ValueError(f"frame has shape {frame.shape}, the video is {w}x{h}")
        if self._proc is None or self._proc.stdin is None:
            raise RuntimeError("VideoWriter.write() outside its with block")
        try:
            self._proc.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        except (BrokenPipeError, OSError):  # ffmpeg stopped reading: it has failed
            raise self._failure(self._finish()) from None
        self.frames += 1

    def _finish(self) -> int:
        """Close ffmpeg's input and wait for it (killed after FINISH_TIMEOUT_S); its status."""
        proc = self._proc
        if proc is None:
            return 0
        with contextlib.suppress(OSError):
            if proc.stdin is not None:
                proc.stdin.close()
        try:
            return proc.wait(timeout=self.FINISH_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return -9

    def _failure(self, status: int) -> OutputError:
        """The one line for an ffmpeg that exited with ``status``, from its last stderr line;
        the temporary file is removed."""
        self._proc = None
        self._target.discard()
        said = ""
        if self._log is not None:
            self._log.seek(0)
            lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
            said = re.sub(r"^\[[^]]*\]\s*", "", lines[-1].strip()) if lines else ""
            self._log.close()
            self._log = None
        if status < 0:
            name = signal.Signals(-status).name if -status in signal.valid_signals() else -status
            reason = f"ffmpeg was stopped by signal {name}"
        else:
            reason = f"ffmpeg exited with status {status}"
        reason += f": {said}" if said else ""
        lowered = said.lower()
        hint = ("the disk is full: free some space or write elsewhere"
                if "no space" in lowered or "too large" in lowered else None)
        return OutputError(self.path, reason, hint=hint)

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.kill()
        if proc is not None:
            proc.wait()
            with contextlib.suppress(OSError):
                if proc.stdin is not None:
                    proc.stdin.close()
        if self._log is not None:
            self._log.close()
            self._log = None
        self._target.discard()

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is not None or self.frames == 0:
            self._kill()  # interrupted, failed, or nothing to show: no file
            return
        # One guard from ffmpeg's finish to the rename: a signal anywhere in it (while ffmpeg
        # finishes the file, between its exit and the rename, between the mode copy and the
        # rename) stops ffmpeg and removes its file; a failed ffmpeg or rename too (a signal
        # just after ffmpeg's exit once left the temporary file beside the target).
        try:
            status = self._finish()
            if status != 0:
                raise self._failure(status)
            self._proc = None
            if self._log is not None:
                self._log.close()
                self._log = None
            self._target.commit()
        except BaseException:
            self._kill()
            raise


class PngFrames:
    """Write frames as ``DIR/frame_00000.png`` ... (the folder is created)."""

    def __init__(self, directory: str | Path, size: tuple[int, int] = (960, 540)) -> None:
        self.path = Path(directory)
        self.size = (int(size[0]), int(size[1]))
        self.frames = 0

    def __enter__(self) -> PngFrames:
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ArmikError(f"cannot create frame folder {self.path}: {err.strerror}") from None
        return self

    def write(self, frame: np.ndarray) -> None:
        """Write ``frame`` (H, W, 3 uint8) as the next numbered PNG."""
        from armik.viewer.capture import save_png

        save_png(frame, self.path / f"frame_{self.frames:05d}.png")
        self.frames += 1

    def __exit__(self, *exc: object) -> None:
        return None


class FrameResampler:
    """Map frames with timestamps [s] to a fixed ``fps``: ``push(t, frame)`` returns how many
    copies of ``frame`` the fixed-rate stream needs now (0 when the window runs faster than
    ``fps``, more than 1 when it stalls). The first frame is output frame 0 at its time."""

    def __init__(self, fps: int = FPS) -> None:
        self.fps = fps
        self.t0: float | None = None
        self.emitted = 0

    def push(self, t: float) -> int:
        """How many copies of the frame shown at time ``t`` [s] the fixed-rate stream needs now."""
        if self.t0 is None:
            self.t0 = t
        due = int(np.floor((t - self.t0) * self.fps + 1e-9)) + 1
        n = max(0, due - self.emitted)
        self.emitted += n
        return n

    @property
    def seconds(self) -> float:
        """Length [s] of the fixed-rate stream so far."""
        return self.emitted / self.fps


class RecordingExtension(BaseExtension):
    """F9 starts and stops recording the window to an MP4 in ``directory`` (30 fps)."""

    def __init__(
        self, directory: str | Path = ".", fps: int = FPS, max_seconds: float = 120.0
    ) -> None:
        self.directory = Path(directory)
        self.fps = fps
        self.max_seconds = max_seconds
        self.writer: VideoWriter | None = None
        self.resampler = FrameResampler(fps)
        self.last_path: Path | None = None

    @property
    def recording(self) -> bool:
        """True while a video is being written."""
        return self.writer is not None

    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """F9 starts or stops recording; True if the action was taken."""
        if action is not Action.TOGGLE_RECORDING:
            return False
        if self.recording:
            self.stop(ctx)
        else:
            self.start(ctx)
        return True

    def _path(self, model_name: str) -> Path:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        base = f"armik_{file_component(model_name)}_{stamp}"
        path, n = self.directory / f"{base}.mp4", 1
        while path.exists():
            path, n = self.directory / f"{base}-{n}.mp4", n + 1
        return path

    def start(self, ctx: ViewerContext) -> None:
        """Start writing the window to a new MP4 (even width and height)."""
        w, h = ctx.frame_size
        size = (w - w % 2, h - h % 2)
        writer = VideoWriter(self._path(ctx.session.model.name), size, self.fps)
        try:
            writer.__enter__()
        except ArmikError as err:
            ctx.notify(str(err), 6.0)
            return
        self.writer = writer
        self.resampler = FrameResampler(self.fps)
        ctx.capture_frames = True
        ctx.notify(f"recording to {writer.path} (F9 stops)")

    def stop(self, ctx: ViewerContext) -> None:
        """Stop recording and close the video file."""
        writer, self.writer = self.writer, None
        ctx.capture_frames = False
        if writer is None:
            return
        try:
            writer.__exit__(None, None, None)
        except ArmikError as err:  # a full disk, ffmpeg failing: said on screen, no file kept
            self.last_path = None
            ctx.notify(f"recording not saved: {err}", 8.0)
            return
        self.last_path = writer.path if writer.frames else None
        ctx.notify(
            f"saved {writer.path} ({writer.frames} frames, {writer.frames / self.fps:.1f} s)"
            if writer.frames
            else "nothing recorded"
        )

    def frame_rendered(self, ctx: ViewerContext, pixels: np.ndarray) -> None:
        """Append the finished frame ``pixels`` (H, W, 3 uint8) to the video, resampled to
        ``fps``."""
        if self.writer is None:
            return
        w, h = self.writer.size
        if pixels.shape[0] < h or pixels.shape[1] < w:
            ctx.notify("window resized: recording stopped")
            self.stop(ctx)
            return
        frame = pixels[:h, :w]
        try:
            for _ in range(self.resampler.push(ctx.time)):
                self.writer.write(frame)
        except ArmikError as err:  # ffmpeg stopped (a full disk): nothing is kept
            writer, self.writer = self.writer, None
            writer.__exit__(type(err), err, None)
            ctx.capture_frames = False
            self.last_path = None
            ctx.notify(f"recording stopped: {err}", 8.0)
            return
        if self.resampler.seconds >= self.max_seconds:
            self.stop(ctx)

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """``REC`` and the recorded length [s] while recording."""
        return [f"REC {self.resampler.seconds:.1f} s (F9 stops)"] if self.recording else []

    def help_lines(self) -> list[tuple[str, str]]:
        """No help rows (F9 is listed from the keymap)."""
        return []  # F9 is listed from the keymap (armik.viewer.input)

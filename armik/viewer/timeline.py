"""The animation timeline in the viewer: keys, playhead, playback, save/load (a ViewerExtension).

Keys (bound in :mod:`armik.viewer.input`, listed in the help overlay):
K add a key at the playhead from the current pose -- in follow mode (torque off, arm moved by
hand) from the servos' present pose (``ctx.link.read()``); Shift+K delete the key at the
playhead; Enter play/pause; O loop; , and . move the playhead by 1/30 s (Shift: 1 s); Alt+, and
Alt+. move the selected key by 1/30 s; N / B jump to the next / previous key; Ctrl+S save the
clip; Ctrl+O load it.

The timeline is drawn as an imgui panel near the bottom of the window, left of the joint panel
and above the message lines (keys as diamonds, the selected key yellow, the playhead as a red
line; click or drag in the bar to scrub). While the playhead moves, the pose
shown is the clip sampled at the playhead. All logic is in plain methods driven by Actions and
``dt``, so tests run it without a window.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from armik.anim.clip import Clip
from armik.anim.sampler import ClipSampler
from armik.anim.spline import Interpolation
from armik.errors import ArmikError
from armik.model.clipfile import empty_clip, load_clip, save_clip
from armik.model.files import file_component
from armik.viewer.extension import BaseExtension, ViewerContext
from armik.viewer.input import Action
from armik.viewer.messages import MESSAGE_ROOM
from armik.viewer.panel import PANEL_ROOM
from armik.viewer.props import PropScene

FRAME = 1.0 / 30.0  # scrub / key-move step [s]
COARSE = 1.0  # Shift scrub step [s]
NEW_KEY_GAP = 1.0  # after a key is appended at the end, the playhead moves on by this [s]
QUIT_CONFIRM_S = 5.0  # a second Esc / Q within this [s] quits with unsaved keys


class TimelineExtension(BaseExtension):
    """Keyframe editing and playback for the session's current model.

    ``clip_path`` is where Ctrl+S saves and Ctrl+O loads (default ``armik_<model>.clip.toml`` in
    ``directory``); ``clip`` an initial clip (it must be for one of the session's models).
    """

    def __init__(
        self,
        clip_path: str | Path | None = None,
        *,
        clip: Clip | None = None,
        directory: str | Path = ".",
        interpolation: Interpolation = Interpolation.CATMULL_ROM,
    ) -> None:
        self.clip_path = None if clip_path is None else Path(clip_path)
        self.directory = Path(directory)
        self.interpolation = interpolation
        self.clip: Clip | None = clip
        self.playhead = 0.0
        self.playing = False
        self.loop = False
        self.selected: int | None = None
        self._sampler: ClipSampler | None = None
        self._sampled: Clip | None = None
        self._stash: dict[str, Clip] = {}  # clips of the models not shown now
        # per model, the clip as last saved or loaded (clips are immutable: an edit makes a
        # new one, so "unsaved" is "not that object")
        self._saved: dict[str, Clip] = {} if clip is None else {clip.model: clip}
        self._quit_asked: float | None = None  # ctx.time [s] of the Esc / Q that asked
        self._props: PropScene | None = None
        self._props_of: Clip | None = None

    # ------------------------------------------------------------------ state helpers

    def clip_for(self, ctx: ViewerContext) -> Clip:
        """The clip being edited for the current model (each model keeps its own clip while
        the user switches between them; a model without one gets an empty clip)."""
        model = ctx.session.model
        if self.clip is None or self.clip.model != model.name:
            if self.clip is not None:  # keep the other model's keys for when it comes back
                self._stash[self.clip.model] = self.clip
            self.clip = self._stash.pop(model.name, None) or empty_clip(
                model, interpolation=self.interpolation
            )
            self.selected = None
        return self.clip

    def sampler(self) -> ClipSampler | None:
        """A sampler of the current clip (cached until the clip changes); None without keys."""
        if self.clip is None or not self.clip.keys:
            return None
        if self._sampled is not self.clip:
            self._sampler, self._sampled = ClipSampler(self.clip), self.clip
        return self._sampler

    def path_for(self, ctx: ViewerContext) -> Path:
        """Where the clip is saved and loaded: ``clip_path``, else ``armik_<model>.clip.toml`` in
        ``directory``."""
        if self.clip_path is not None:
            return self.clip_path
        return self.directory / f"armik_{file_component(ctx.session.model.name)}.clip.toml"

    def _show_playhead(self, ctx: ViewerContext) -> None:
        s = self.sampler()
        if s is not None:
            ctx.session.set_q(s.pose(self.playhead), record=False)

    def _set_playhead(self, ctx: ViewerContext, t: float) -> None:
        self.playhead = max(0.0, float(t))
        clip = self.clip_for(ctx)
        near = clip.key_index_near(self.playhead, tol=0.5 * FRAME)
        if near is not None:
            self.selected = near
        self._show_playhead(ctx)

    def _captured_pose(self, ctx: ViewerContext) -> Any:
        link = ctx.link
        if link is not None and link.status().following:
            q = link.read()
            if q is None:
                raise ArmikError("no servo reading yet; wait for the arm to report its pose")
            return q
        return ctx.session.q

    # ------------------------------------------------------------------ actions

    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """Run a timeline key (K, Delete, play, loop, scrub, N / B, save, load); a file error
        becomes a notice. True if the action was the timeline's."""
        if action is Action.QUIT:
            return self._hold_quit(ctx)
        handler = _HANDLERS.get(action)
        if handler is None:
            return False
        try:
            handler(self, ctx)
        except ArmikError as err:
            ctx.notify(str(err), 6.0)
        return True

    def unsaved(self) -> list[Clip]:
        """Clips with keys that differ from what was last saved or loaded (every model's)."""
        clips = [self.clip, *self._stash.values()]
        return [c for c in clips if c is not None and c.keys and c is not self._saved.get(c.model)]

    def _hold_quit(self, ctx: ViewerContext) -> bool:
        """Esc / Q with unsaved keys asks first (True: the quit is held); a second one within
        :data:`QUIT_CONFIRM_S` quits, and :meth:`on_exit` keeps a recovery copy."""
        pending = self.unsaved()
        if not pending:
            return False
        asked = self._quit_asked
        if asked is not None and 0.0 <= ctx.time - asked <= QUIT_CONFIRM_S:
            return False
        self._quit_asked = ctx.time
        n = sum(len(c.keys) for c in pending)
        models = ", ".join(c.model for c in pending)
        ctx.notify(f"{n} unsaved clip keys ({models}): Ctrl+S saves; Esc / Q again quits "
                   f"(the keys are kept in a recovery file)", QUIT_CONFIRM_S)
        return True

    def recovery_path(self, model: str) -> Path:
        """Where :meth:`on_exit` keeps ``model``'s unsaved clip: next to ``clip_path``, else
        in ``directory``."""
        folder = self.directory if self.clip_path is None else self.clip_path.parent
        return folder / f"armik_{file_component(model)}.recovery.clip.toml"

    def on_exit(self, ctx: ViewerContext) -> list[Path]:
        """The window is closing (Esc / Q confirmed, window closed, Ctrl-C): each clip with
        unsaved keys is written to :meth:`recovery_path`, and stderr says where (one line per
        clip). Returns the files written; a file that cannot be written is said, not raised."""
        import sys

        written = []
        for clip in self.unsaved():
            path = self.recovery_path(clip.model)
            try:
                save_clip(clip, path)
            except ArmikError as err:
                print(f"armik: {len(clip.keys)} unsaved clip keys of '{clip.model}' are lost: "
                      f"{err}", file=sys.stderr)
                continue
            written.append(path)
            print(f"armik: {len(clip.keys)} unsaved clip keys of '{clip.model}' kept in {path} "
                  f"(load: armik view {clip.model}, then Ctrl+O with that file as the clip)",
                  file=sys.stderr)
        return written

    def add_key(self, ctx: ViewerContext) -> None:
        """Key the current pose at the playhead (replacing a key within half a frame)."""
        clip = self.clip_for(ctx)
        q = self._captured_pose(ctx)
        appended = not clip.keys or self.playhead > clip.end + 0.5 * FRAME
        self.clip = clip.with_key(self.playhead, q, tol=0.5 * FRAME)
        self.selected = self.clip.key_index_near(self.playhead, tol=0.5 * FRAME)
        source = "servos" if q is not ctx.session.q else "pose"
        ctx.notify(
            f"key {self.selected} at {self.playhead:.2f} s from the {source} "
            f"({len(self.clip.keys)} keys)"
        )
        if appended:
            self.playhead += NEW_KEY_GAP

    def delete_key(self, ctx: ViewerContext) -> None:
        """Delete the key at the playhead, if there is one."""
        clip = self.clip_for(ctx)
        i = clip.key_index_near(self.playhead, tol=0.5 * FRAME)
        if i is None:
            ctx.notify(f"no key at {self.playhead:.2f} s to delete (N / B jump to keys)")
            return
        self.clip = clip.without_key(i)
        self.selected = None
        ctx.notify(f"deleted the key at {self.playhead:.2f} s ({len(self.clip.keys)} left)")

    def play_pause(self, ctx: ViewerContext) -> None:
        """Start or pause playback (needs two keys)."""
        clip = self.clip_for(ctx)
        if len(clip.keys) < 2:
            self.playing = False
            ctx.notify("add at least two keys (K) to play")
            return
        self.playing = not self.playing
        if self.playing and self.playhead >= clip.end:
            self.playhead = clip.start
        self._show_playhead(ctx)

    def toggle_loop(self, ctx: ViewerContext) -> None:
        """Switch looping on or off."""
        self.loop = not self.loop
        ctx.notify(f"loop {'on' if self.loop else 'off'}")

    def scrub(self, ctx: ViewerContext, dt: float) -> None:
        """Pause and move the playhead by ``dt`` [s]."""
        self.playing = False
        self._set_playhead(ctx, self.playhead + dt)

    def move_key(self, ctx: ViewerContext, dt: float) -> None:
        """Move the selected key by ``dt`` [s], keeping a frame from its neighbours."""
        clip = self.clip_for(ctx)
        i = self.selected
        if i is None or i >= len(clip.keys):
            ctx.notify("no key selected: jump to one with N / B")
            return
        lo, hi = clip.key_time_bounds(i, FRAME)
        t = min(max(clip.keys[i].time + dt, max(lo, 0.0)), hi)
        self.clip = clip.with_key_moved(i, t)
        self.playhead = t
        self._show_playhead(ctx)

    def jump(self, ctx: ViewerContext, direction: int) -> None:
        """Move the playhead to the next key (``direction`` > 0) or the previous one."""
        clip = self.clip_for(ctx)
        times = [k.time for k in clip.keys]
        eps = 0.5 * FRAME
        cands = (
            [t for t in times if t > self.playhead + eps]
            if direction > 0
            else [t for t in times if t < self.playhead - eps]
        )
        if not cands:
            return
        self.playing = False
        self._set_playhead(ctx, cands[0] if direction > 0 else cands[-1])

    def save(self, ctx: ViewerContext) -> None:
        """Save the clip to :meth:`path_for` (refused without keys)."""
        clip = self.clip_for(ctx)
        if not clip.keys:
            ctx.notify("nothing to save: add keys with K")
            return
        path = save_clip(clip, self.path_for(ctx))
        self._saved[clip.model] = clip
        ctx.notify(f"saved {len(clip.keys)} keys to {path}")

    def load(self, ctx: ViewerContext) -> None:
        """Load the clip from :meth:`path_for` and go to its start."""
        path = self.path_for(ctx)
        self.clip = load_clip(path, ctx.session.model)
        self._saved[self.clip.model] = self.clip
        self.selected, self.playing = None, False
        self._set_playhead(ctx, self.clip.start)
        ctx.notify(f"loaded {path}: {len(self.clip.keys)} keys, {self.clip.duration:.2f} s")

    # ------------------------------------------------------------------ per frame

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """While playing, advance the playhead by ``dt`` [s] and pose the model from the clip."""
        if not self.playing:
            return
        clip = self.clip_for(ctx)
        if len(clip.keys) < 2:
            self.playing = False
            return
        t = self.playhead + dt
        if t > clip.end:
            if self.loop:
                t = clip.start + (t - clip.end) % clip.duration
            else:
                t, self.playing = clip.end, False
        self.playhead = t
        self._show_playhead(ctx)

    def prop_scene(self, ctx: ViewerContext) -> PropScene | None:
        """The current clip's props for the model shown (cached until the clip changes)."""
        clip = self.clip
        if clip is None or not clip.props or clip.model != ctx.session.model.name:
            return None
        if self._props_of is not clip:
            self._props, self._props_of = PropScene(ctx.session.model, clip), clip
        return self._props

    def draw_scene(self, ctx: ViewerContext) -> None:
        """The clip's props at the playhead, held ones on the links as shown."""
        scene = self.prop_scene(ctx)
        if scene is None or ctx.renderer is None:
            return
        ctx.renderer.draw_model(scene.links, scene.poses(self.playhead, ctx.session.poses()))

    def on_model_changed(self, ctx: ViewerContext) -> None:
        """Stop playback and start from 0 s with the new model's clip."""
        self.playing = False
        self.playhead = 0.0
        self.clip_for(ctx)

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """The timeline's line for the HUD: keys, span [s], playhead [s], playing or paused."""
        clip = self.clip_for(ctx)
        state = "playing" if self.playing else "paused"
        if clip.keys:
            span = f"{len(clip.keys)} keys, {clip.start:.2f}-{clip.end:.2f} s"
        else:
            span = "no keys yet (K adds one at the playhead)"
        loop = ", loop" if self.loop else ""
        follow = ""
        status = ctx.status()
        if status is not None and status.following:
            follow = " | K takes the servos' pose"
        return [f"clip: {span} | t = {self.playhead:.2f} s, {state}{loop}{follow}"]

    def help_lines(self) -> list[tuple[str, str]]:
        # The keys themselves are listed from the keymap (armik.viewer.input); add the mouse.
        """The timeline bar's mouse row for the help overlay."""
        return [("timeline bar", "click or drag to move the playhead")]

    def draw_ui(self, ctx: ViewerContext) -> None:
        """Draw the timeline bar at the bottom of the window."""
        _draw_timeline(self, ctx)

    def time_at_x(self, x: float, x0: float, width: float) -> float:
        """Time [s] under pixel column ``x`` of a bar starting at ``x0`` and ``width`` wide."""
        return max(0.0, (x - x0) / max(width, 1.0) * self.visible_span())

    def visible_span(self) -> float:
        """Seconds shown by the bar: from 0 to a little past the last key or the playhead."""
        end = self.clip.end if self.clip is not None and self.clip.keys else 0.0
        return max(end, self.playhead, 1.0) + 0.5


def anim_extensions(
    clip_path: str | Path | None = None, directory: str | Path = "."
) -> list[BaseExtension]:
    """The animation extensions for ``run_viewer``: the timeline and F9 window recording."""
    from armik.viewer.video import RecordingExtension

    return [TimelineExtension(clip_path, directory=directory), RecordingExtension(directory)]


_HANDLERS = {
    Action.ADD_KEYFRAME: TimelineExtension.add_key,
    Action.DELETE_KEYFRAME: TimelineExtension.delete_key,
    Action.PLAY_PAUSE: TimelineExtension.play_pause,
    Action.TOGGLE_LOOP: TimelineExtension.toggle_loop,
    Action.SCRUB_BACK: lambda self, ctx: self.scrub(ctx, -FRAME),
    Action.SCRUB_FORWARD: lambda self, ctx: self.scrub(ctx, FRAME),
    Action.SCRUB_BACK_COARSE: lambda self, ctx: self.scrub(ctx, -COARSE),
    Action.SCRUB_FORWARD_COARSE: lambda self, ctx: self.scrub(ctx, COARSE),
    Action.KEY_EARLIER: lambda self, ctx: self.move_key(ctx, -FRAME),
    Action.KEY_LATER: lambda self, ctx: self.move_key(ctx, FRAME),
    Action.NEXT_KEY: lambda self, ctx: self.jump(ctx, 1),
    Action.PREV_KEY: lambda self, ctx: self.jump(ctx, -1),
    Action.SAVE_CLIP: TimelineExtension.save,
    Action.LOAD_CLIP: TimelineExtension.load,
}


PANEL_H = 64.0
BAR_H = 22.0


def _draw_timeline(ext: TimelineExtension, ctx: ViewerContext) -> None:
    """The bottom panel: play button, loop box, status, and the key/playhead bar."""
    from imgui_bundle import imgui

    def col(r: float, g: float, b: float, a: float = 1.0) -> int:
        return int(imgui.color_convert_float4_to_u32(imgui.ImVec4(r, g, b, a)))

    clip = ext.clip_for(ctx)
    w, h = ctx.frame_size
    width = max(200.0, w - PANEL_ROOM - 8.0)  # clear of the side panel
    top = max(0.0, h - MESSAGE_ROOM - PANEL_H)  # above the viewer's messages
    imgui.set_next_window_pos(imgui.ImVec2(8.0, top), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(width, PANEL_H), imgui.Cond_.always)
    f = imgui.WindowFlags_
    flags = (
        f.no_title_bar
        | f.no_resize
        | f.no_move
        | f.no_scrollbar
        | f.no_saved_settings
        | f.no_collapse
        | f.no_focus_on_appearing
    )
    imgui.begin("##armik-timeline", None, flags)
    if imgui.button("Pause" if ext.playing else "Play"):
        ext.play_pause(ctx)
    imgui.same_line()
    _, ext.loop = imgui.checkbox("loop", ext.loop)
    imgui.same_line()
    imgui.text(ext.hud_lines(ctx)[0])
    origin = imgui.get_cursor_screen_pos()
    width = imgui.get_content_region_avail().x
    imgui.invisible_button("##armik-timeline-bar", imgui.ImVec2(max(width, 1.0), BAR_H))
    if imgui.is_item_active():
        ext.playing = False
        ext._set_playhead(ctx, ext.time_at_x(imgui.get_mouse_pos().x, origin.x, width))
    dl = imgui.get_window_draw_list()
    x0, y0, y1 = origin.x, origin.y, origin.y + BAR_H
    dl.add_rect_filled(imgui.ImVec2(x0, y0), imgui.ImVec2(x0 + width, y1), col(0.13, 0.13, 0.15))
    span = ext.visible_span()

    def x_of(t: float) -> float:
        return float(x0 + t / span * width)

    for sec in range(int(span) + 1):
        x = x_of(float(sec))
        dl.add_line(imgui.ImVec2(x, y1 - 6), imgui.ImVec2(x, y1), col(0.5, 0.5, 0.55))
        dl.add_text(imgui.ImVec2(x + 2, y0), col(0.55, 0.55, 0.6), f"{sec}")
    if len(clip.keys) >= 2:
        dl.add_line(
            imgui.ImVec2(x_of(clip.start), y0 + BAR_H / 2),
            imgui.ImVec2(x_of(clip.end), y0 + BAR_H / 2),
            col(0.35, 0.5, 0.7),
            2.0,
        )
    ym = y0 + BAR_H / 2
    for i, key in enumerate(clip.keys):
        x, r = x_of(key.time), 6.0
        c = col(1.0, 0.8, 0.2) if i == ext.selected else col(0.85, 0.85, 0.9)
        dl.add_quad_filled(
            imgui.ImVec2(x, ym - r),
            imgui.ImVec2(x + r, ym),
            imgui.ImVec2(x, ym + r),
            imgui.ImVec2(x - r, ym),
            c,
        )
    xp = x_of(ext.playhead)
    dl.add_line(imgui.ImVec2(xp, y0), imgui.ImVec2(xp, y1), col(0.95, 0.25, 0.2), 2.0)
    imgui.end()

"""The viewer's own handlers for key / menu :class:`~armik.viewer.input.Action` s.

Reserved actions owned by other parts (animation, skinning, hardware) are handled by their
extensions; if none consumed one, the HUD says it is not available here.
"""

from __future__ import annotations

from typing import Any, Protocol

from armik.control.io import torque_refusal
from armik.control.session import Mode
from armik.core.tasks import Aim
from armik.errors import ArmikError
from armik.viewer.input import Action, model_index
from armik.viewer.pointer import PointerHost
from armik.viewer.views import Layout, frame_in

DAMPING_FACTOR = 2.0


class ActionHost(PointerHost, Protocol):
    """What a key action may change in the viewer (the app implements it): what the pointer
    sees, the view's flags, and the few operations that touch more than one piece of state."""

    link: Any  # an ArmLink or None
    show_help: bool
    show_axes: bool
    running: bool

    def model_changed(self, *, notify_extensions: bool = True) -> None:
        """After the session switched models."""

    def layout(self) -> Layout:
        """What covers the window."""

    def reset_view(self) -> None:
        """The default view of the model."""

    def request_screenshot(self) -> None:
        """Save a PNG of the next frame."""

_NOT_HERE = {
    Action.ADD_KEYFRAME,
    Action.DELETE_KEYFRAME,
    Action.PLAY_PAUSE,
    Action.TOGGLE_LOOP,
    Action.SCRUB_BACK,
    Action.SCRUB_FORWARD,
    Action.SCRUB_BACK_COARSE,
    Action.SCRUB_FORWARD_COARSE,
    Action.KEY_EARLIER,
    Action.KEY_LATER,
    Action.NEXT_KEY,
    Action.PREV_KEY,
    Action.SAVE_CLIP,
    Action.LOAD_CLIP,
    Action.TOGGLE_RECORDING,
    Action.CYCLE_SKIN,
    Action.TOGGLE_TORQUE,
    Action.EMERGENCY_STOP,
    Action.TOGGLE_FOLLOW,
}
_LINK_ACTIONS = (Action.TOGGLE_TORQUE, Action.EMERGENCY_STOP, Action.TOGGLE_FOLLOW)


def _link_action(app: ActionHost, action: Action) -> bool:
    """T / E / G through the ArmLink given to the viewer (when no extension took them)."""
    link, s, ctx = app.link, app.session, app.ctx
    if link is None:
        return False
    st = link.status()
    if action is Action.EMERGENCY_STOP:
        link.emergency_stop()
        ctx.notify("EMERGENCY STOP: torque off on every servo (T turns it back on)", 8.0)
    elif action is Action.TOGGLE_TORQUE:
        on = not st.torque_on
        refusal = torque_refusal(st) if on else None
        if refusal is not None:  # nothing to switch on: the pose on screen stays as it is
            ctx.notify(refusal)
            return True
        if on:  # hold the arm where it is now rather than jump back to the old goal
            present = link.read()
            if present is not None:
                s.set_q(present)
        link.set_torque(on)
        ctx.notify(f"torque {'on' if on else 'off'}")
    else:
        link.set_follow(not st.following)
        ctx.notify("follow mode: move the arm by hand" if not st.following else "follow off")
    return True


def _remove_pin(app: ActionHost) -> None:
    from armik.viewer.pointer import remove_pin_under

    if remove_pin_under(app):
        app.ctx.notify(f"pin removed ({len(app.session.pins)} left)")
    else:
        app.ctx.notify("no pin under the cursor or selected")


def _orient_action(app: ActionHost, action: Action) -> None:
    s, ctx = app.session, app.ctx
    if s.pick is None:
        key = "L" if action is Action.PIN_ORIENTATION else "A"
        ctx.notify(f"left-click a link first, then press {key}")
        return
    if action is Action.PIN_ORIENTATION:
        s.add_orient()
        what = "orientation"
    else:
        aim = s.orients[s.add_aim()]
        axis = aim.axis if isinstance(aim, Aim) else (0.0, 0.0, 0.0)
        what = f"axis {tuple(round(float(v), 2) for v in axis)}"
    hint = "" if s.mode is Mode.IK else "; Space switches to IK"
    ctx.notify(f"{s.pick.link}: {what} pinned (drag a ring to turn it){hint}")


def handle_action(app: ActionHost, action: Action) -> None:
    """Carry out a key ``action`` on the app's session and view (the viewer's own handler, after the
    extensions declined it)."""
    s, ctx = app.session, app.ctx
    idx = model_index(action)
    if idx is not None:
        if idx == s.model_index:
            return
        try:
            ok = s.select_model(idx)
        except ArmikError as err:
            ctx.notify(f"cannot load model {idx + 1}: {err}", seconds=6.0)
            return
        if ok:
            app.model_changed()
            ctx.notify(f"model {s.model.name}")
        else:
            ctx.notify(f"no model {idx + 1} (there are {len(s.models)})")
        return
    if action is Action.TOGGLE_MODE:
        mode = s.toggle_mode()
        ctx.notify(f"{mode.label} mode")
    elif action is Action.NEXT_JOINT:
        s.select_entry(+1)
    elif action is Action.PREV_JOINT:
        s.select_entry(-1)
    elif action in (
        Action.JOINT_INC,
        Action.JOINT_DEC,
        Action.JOINT_INC_FINE,
        Action.JOINT_DEC_FINE,
    ):
        up = action in (Action.JOINT_INC, Action.JOINT_INC_FINE)
        s.nudge(+1 if up else -1, fine=action in (Action.JOINT_INC_FINE, Action.JOINT_DEC_FINE),
                key=getattr(app, "held_key", None))  # a held key's repeats: one undo step
    elif action is Action.ADD_PIN:
        if s.pick is None:
            ctx.notify("left-click a link first, then press P to pin that point")
        else:
            s.add_pin()
            hint = "" if s.mode is Mode.IK else "; Space switches to IK"
            ctx.notify(f"pin {len(s.pins)} on {s.pins[-1].link}{hint}")
    elif action in (Action.PIN_ORIENTATION, Action.PIN_AIM):
        _orient_action(app, action)
    elif action is Action.REMOVE_PIN:
        _remove_pin(app)
    elif action is Action.CLEAR_PINS:
        if s.clear_pins():
            ctx.notify("pins cleared")
    elif action is Action.REST_POSE:
        s.rest()
    elif action is Action.UNDO:
        ctx.notify("undo" if s.undo() else "nothing to undo")
    elif action is Action.REDO:
        ctx.notify("redo" if s.redo() else "nothing to redo")
    elif action is Action.HELP:
        app.show_help = not app.show_help
    elif action is Action.SCREENSHOT:
        app.request_screenshot()
    elif action is Action.QUIT:
        app.running = False
    elif action is Action.FRAME_MODEL:
        from armik.viewer.render import model_bounds

        pts = model_bounds(s.model.links, s.model.forward(s.q))
        app.camera, _ = frame_in(app.camera, pts, app.size, app.layout())
    elif action is Action.RESET_VIEW:
        app.reset_view()
    elif action is Action.DAMPING_UP:
        ctx.notify(f"damping {s.scale_damping(DAMPING_FACTOR):.2g}")
    elif action is Action.DAMPING_DOWN:
        ctx.notify(f"damping {s.scale_damping(1.0 / DAMPING_FACTOR):.2g}")
    elif action is Action.IK_BUDGET_UP:
        ctx.notify(f"IK budget {1e3 * s.change_budget(2.0):.3g} ms/frame")
    elif action is Action.IK_BUDGET_DOWN:
        ctx.notify(f"IK budget {1e3 * s.change_budget(0.5):.3g} ms/frame")
    elif action is Action.TOGGLE_AXES:
        app.show_axes = not app.show_axes
    elif action in _LINK_ACTIONS and _link_action(app, action):
        return
    elif action in _NOT_HERE:
        ctx.notify(f"{action.description}: not available in this viewer")

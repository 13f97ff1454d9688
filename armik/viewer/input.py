"""The ONE keymap: raw pygame events become neutral :class:`Action` s and pointer events.

Every key of the viewer is bound here, including the ones whose handlers live elsewhere
(animation, skinning, hardware): extensions receive :class:`Action` values through
``ViewerExtension.on_action`` and never look at pygame key codes. The help overlay is generated
from :data:`KEYMAP` and :data:`MOUSE_HELP`, so it always lists every binding.

Mouse scheme (one, documented in the help overlay):

* left click picks a link (in IK mode: the point a pin will be added at with P);
* in IK mode, left-drag on a link moves the pressed point (a temporary pin, kept with Shift),
  on a pin moves its target, on a rotation ring turns the orientation target (Shift: 15 deg
  steps); drags move in the plane facing the camera, or in a planar chain's own plane,
* right-drag orbits, middle-drag or Shift+right-drag pans, the wheel zooms.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum, Flag, auto

import pygame


class Action(Enum):
    """What the user asked for, independent of which key they pressed."""

    # posing (viewer)
    TOGGLE_MODE = "toggle FK / IK mode"
    MODEL_1 = "model 1"
    MODEL_2 = "model 2"
    MODEL_3 = "model 3"
    MODEL_4 = "model 4"
    MODEL_5 = "model 5"
    MODEL_6 = "model 6"
    MODEL_7 = "model 7"
    MODEL_8 = "model 8"
    MODEL_9 = "model 9"
    NEXT_JOINT = "select next joint"
    PREV_JOINT = "select previous joint"
    JOINT_INC = "increase selected joint"
    JOINT_DEC = "decrease selected joint"
    JOINT_INC_FINE = "increase selected joint (fine)"
    JOINT_DEC_FINE = "decrease selected joint (fine)"
    ADD_PIN = "add an IK pin at the picked point"
    PIN_ORIENTATION = "pin the picked link's orientation too (Orient)"
    PIN_AIM = "pin one axis of the picked link (Aim: along the bone into it)"
    REMOVE_PIN = "remove the pin under the cursor (or the selected pin)"
    CLEAR_PINS = "clear all pins"
    REST_POSE = "reset pose to rest"
    UNDO = "undo pose / pin edit"
    REDO = "redo"
    HELP = "show / hide this help"
    SCREENSHOT = "save a PNG screenshot"
    QUIT = "quit"
    FRAME_MODEL = "frame the model"
    RESET_VIEW = "reset the view"
    DAMPING_UP = "IK damping x2"
    DAMPING_DOWN = "IK damping /2"
    IK_BUDGET_UP = "IK time budget per frame x2"
    IK_BUDGET_DOWN = "IK time budget per frame /2"
    TOGGLE_AXES = "show / hide joint axes"
    # animation (armik.anim's viewer extension)
    ADD_KEYFRAME = "add keyframe at playhead (follow mode: from the servos)"
    DELETE_KEYFRAME = "delete keyframe at playhead"
    PLAY_PAUSE = "play / pause"
    TOGGLE_LOOP = "loop on / off"
    SCRUB_BACK = "playhead -1/30 s"
    SCRUB_FORWARD = "playhead +1/30 s"
    SCRUB_BACK_COARSE = "playhead -1 s"
    SCRUB_FORWARD_COARSE = "playhead +1 s"
    KEY_EARLIER = "move selected key earlier"
    KEY_LATER = "move selected key later"
    NEXT_KEY = "next keyframe"
    PREV_KEY = "previous keyframe"
    SAVE_CLIP = "save clip"
    LOAD_CLIP = "load clip"
    TOGGLE_RECORDING = "start / stop recording the window to a video"
    # skinning
    CYCLE_SKIN = "cycle skin / skin + skeleton (x-ray) / skeleton"
    # hardware (armik mirror)
    TOGGLE_TORQUE = "torque on / off"
    EMERGENCY_STOP = "emergency stop (torque off)"
    TOGGLE_FOLLOW = "follow mode (move the arm by hand)"

    @property
    def description(self) -> str:
        """The action as the help overlay describes it."""
        return str(self.value)


MODEL_ACTIONS: tuple[Action, ...] = tuple(Action[f"MODEL_{i}"] for i in range(1, 10))
#: Keys for a connected arm (``armik mirror``): not listed where there is no arm.
HARDWARE_ACTIONS: tuple[Action, ...] = (
    Action.TOGGLE_TORQUE, Action.EMERGENCY_STOP, Action.TOGGLE_FOLLOW,
)


def model_index(action: Action) -> int | None:
    """0-based model index of a MODEL_n action, else None."""
    try:
        return MODEL_ACTIONS.index(action)
    except ValueError:
        return None


class Mod(Flag):
    """Modifier keys that matter to the keymap (Caps/Num lock are ignored)."""

    NONE = 0
    SHIFT = auto()
    CTRL = auto()
    ALT = auto()


def mods_from_pygame(mod: int) -> Mod:
    """The modifier keys held, from pygame's ``event.mod`` bits."""
    m = Mod.NONE
    if mod & pygame.KMOD_SHIFT:
        m |= Mod.SHIFT
    if mod & pygame.KMOD_CTRL:
        m |= Mod.CTRL
    if mod & pygame.KMOD_ALT:
        m |= Mod.ALT
    return m


@dataclass(frozen=True)
class Binding:
    """``key`` (a pygame key code) with exactly ``mods`` triggers ``action``; ``label`` is how
    the help overlay writes it."""

    key: int
    mods: Mod
    action: Action
    label: str


def _b(key: int, action: Action, label: str, mods: Mod = Mod.NONE) -> Binding:
    return Binding(key, mods, action, label)


_S, _C, _A = Mod.SHIFT, Mod.CTRL, Mod.ALT
A = Action

KEYMAP: tuple[Binding, ...] = (
    _b(pygame.K_SPACE, A.TOGGLE_MODE, "Space"),
    *(_b(getattr(pygame, f"K_{i}"), MODEL_ACTIONS[i - 1], str(i)) for i in range(1, 10)),
    *(_b(getattr(pygame, f"K_KP{i}"), MODEL_ACTIONS[i - 1], f"keypad {i}") for i in range(1, 10)),
    _b(pygame.K_TAB, A.NEXT_JOINT, "Tab"),
    _b(pygame.K_TAB, A.PREV_JOINT, "Shift+Tab", _S),
    _b(pygame.K_RIGHT, A.JOINT_INC, "Right"),
    _b(pygame.K_UP, A.JOINT_INC, "Up"),
    _b(pygame.K_RIGHTBRACKET, A.JOINT_INC, "]"),
    _b(pygame.K_LEFT, A.JOINT_DEC, "Left"),
    _b(pygame.K_DOWN, A.JOINT_DEC, "Down"),
    _b(pygame.K_LEFTBRACKET, A.JOINT_DEC, "["),
    _b(pygame.K_RIGHT, A.JOINT_INC_FINE, "Shift+Right", _S),
    _b(pygame.K_UP, A.JOINT_INC_FINE, "Shift+Up", _S),
    _b(pygame.K_RIGHTBRACKET, A.JOINT_INC_FINE, "Shift+]", _S),
    _b(pygame.K_LEFT, A.JOINT_DEC_FINE, "Shift+Left", _S),
    _b(pygame.K_DOWN, A.JOINT_DEC_FINE, "Shift+Down", _S),
    _b(pygame.K_LEFTBRACKET, A.JOINT_DEC_FINE, "Shift+[", _S),
    _b(pygame.K_p, A.ADD_PIN, "P"),
    _b(pygame.K_l, A.PIN_ORIENTATION, "L"),
    _b(pygame.K_a, A.PIN_AIM, "A"),
    _b(pygame.K_x, A.REMOVE_PIN, "X"),
    _b(pygame.K_DELETE, A.REMOVE_PIN, "Delete"),
    _b(pygame.K_c, A.CLEAR_PINS, "C"),
    _b(pygame.K_r, A.REST_POSE, "R"),
    _b(pygame.K_z, A.UNDO, "Ctrl+Z", _C),
    _b(pygame.K_y, A.REDO, "Ctrl+Y", _C),
    _b(pygame.K_z, A.REDO, "Ctrl+Shift+Z", _C | _S),
    _b(pygame.K_h, A.HELP, "H"),
    _b(pygame.K_F1, A.HELP, "F1"),
    _b(pygame.K_F12, A.SCREENSHOT, "F12"),
    _b(pygame.K_ESCAPE, A.QUIT, "Esc"),
    _b(pygame.K_q, A.QUIT, "Q"),
    _b(pygame.K_q, A.QUIT, "Ctrl+Q", _C),
    _b(pygame.K_f, A.FRAME_MODEL, "F"),
    _b(pygame.K_HOME, A.RESET_VIEW, "Home"),
    _b(pygame.K_PLUS, A.DAMPING_UP, "+"),
    _b(pygame.K_EQUALS, A.DAMPING_UP, "="),
    _b(pygame.K_KP_PLUS, A.DAMPING_UP, "keypad +"),
    _b(pygame.K_MINUS, A.DAMPING_DOWN, "-"),
    _b(pygame.K_KP_MINUS, A.DAMPING_DOWN, "keypad -"),
    _b(pygame.K_PAGEUP, A.IK_BUDGET_UP, "PageUp"),
    _b(pygame.K_PAGEDOWN, A.IK_BUDGET_DOWN, "PageDown"),
    _b(pygame.K_j, A.TOGGLE_AXES, "J"),
    # animation
    _b(pygame.K_k, A.ADD_KEYFRAME, "K"),
    _b(pygame.K_k, A.DELETE_KEYFRAME, "Shift+K", _S),
    _b(pygame.K_RETURN, A.PLAY_PAUSE, "Enter"),
    _b(pygame.K_KP_ENTER, A.PLAY_PAUSE, "keypad Enter"),
    _b(pygame.K_o, A.TOGGLE_LOOP, "O"),
    _b(pygame.K_COMMA, A.SCRUB_BACK, ","),
    _b(pygame.K_PERIOD, A.SCRUB_FORWARD, "."),
    _b(pygame.K_COMMA, A.SCRUB_BACK_COARSE, "Shift+,", _S),
    _b(pygame.K_PERIOD, A.SCRUB_FORWARD_COARSE, "Shift+.", _S),
    _b(pygame.K_LESS, A.SCRUB_BACK_COARSE, "<"),
    _b(pygame.K_GREATER, A.SCRUB_FORWARD_COARSE, ">"),
    _b(pygame.K_COMMA, A.KEY_EARLIER, "Alt+,", _A),
    _b(pygame.K_PERIOD, A.KEY_LATER, "Alt+.", _A),
    _b(pygame.K_n, A.NEXT_KEY, "N"),
    _b(pygame.K_b, A.PREV_KEY, "B"),
    _b(pygame.K_s, A.SAVE_CLIP, "Ctrl+S", _C),
    _b(pygame.K_o, A.LOAD_CLIP, "Ctrl+O", _C),
    _b(pygame.K_F9, A.TOGGLE_RECORDING, "F9"),
    # skinning
    _b(pygame.K_v, A.CYCLE_SKIN, "V"),
    # hardware
    _b(pygame.K_t, A.TOGGLE_TORQUE, "T"),
    _b(pygame.K_e, A.EMERGENCY_STOP, "E"),
    _b(pygame.K_g, A.TOGGLE_FOLLOW, "G"),
)

_LOOKUP: dict[tuple[int, Mod], Action] = {}
for _binding in KEYMAP:
    _LOOKUP.setdefault((_binding.key, _binding.mods), _binding.action)
del _binding


#: The actions a held key repeats (steps of a joint, a selection, the playhead, an undo); every
#: other action happens once per press, however long the key is held.
REPEATABLE = frozenset({
    Action.NEXT_JOINT, Action.PREV_JOINT, Action.JOINT_INC, Action.JOINT_DEC,
    Action.JOINT_INC_FINE, Action.JOINT_DEC_FINE, Action.UNDO, Action.REDO,
    Action.DAMPING_UP, Action.DAMPING_DOWN, Action.IK_BUDGET_UP, Action.IK_BUDGET_DOWN,
    Action.SCRUB_BACK, Action.SCRUB_FORWARD, Action.SCRUB_BACK_COARSE,
    Action.SCRUB_FORWARD_COARSE, Action.KEY_EARLIER, Action.KEY_LATER, Action.NEXT_KEY,
    Action.PREV_KEY,
})


def translate(event: pygame.event.Event, mods: int | Mod | None = None) -> Action | None:
    """The :class:`Action` a KEYDOWN event means, or None (other events, unbound keys).

    ``mods`` overrides the event's own modifier state (pygame ``KMOD_*`` bits or a
    :class:`Mod`). An exact (key, modifiers) binding wins; otherwise Shift is ignored (so
    Shift+= is "+", Shift+Q quits), but a key held with Ctrl or Alt and no binding of its own does
    nothing (Ctrl+C does not clear the pins).
    """
    if event.type != pygame.KEYDOWN:
        return None
    if mods is None:
        mods = getattr(event, "mod", 0)
    m = mods if isinstance(mods, Mod) else mods_from_pygame(int(mods))
    key = int(event.key)
    action = _LOOKUP.get((key, m))
    if action is None and Mod.SHIFT in m:
        action = _LOOKUP.get((key, m & ~Mod.SHIFT))
    return action


# ---------------------------------------------------------------------------- pointer
class Button(Enum):
    """A mouse button (pygame's numbering)."""
    LEFT = 1
    MIDDLE = 2
    RIGHT = 3


class PointerKind(Enum):
    """What a pointer event is: press, release, move or wheel."""
    PRESS = auto()
    RELEASE = auto()
    MOVE = auto()
    WHEEL = auto()


@dataclass(frozen=True)
class PointerEvent:
    """A mouse event in window pixels (origin top-left, y down). ``button`` is None for moves
    and wheel; ``wheel`` is the vertical wheel steps (positive = away from the user)."""

    kind: PointerKind
    pos: tuple[int, int]
    button: Button | None = None
    rel: tuple[int, int] = (0, 0)
    wheel: float = 0.0
    mods: Mod = Mod.NONE


def translate_pointer(event: pygame.event.Event, mods: int | Mod = 0) -> PointerEvent | None:
    """Mouse events as :class:`PointerEvent`; None for anything else (and for wheel "buttons"
    4/5, which pygame also reports as MOUSEWHEEL). ``mods`` is the current modifier state."""
    m = mods if isinstance(mods, Mod) else mods_from_pygame(int(mods))
    if event.type in (pygame.MOUSEBUTTONDOWN, pygame.MOUSEBUTTONUP):
        if event.button not in (1, 2, 3):
            return None
        kind = PointerKind.PRESS if event.type == pygame.MOUSEBUTTONDOWN else PointerKind.RELEASE
        return PointerEvent(kind, tuple(event.pos), Button(event.button), mods=m)
    if event.type == pygame.MOUSEMOTION:
        return PointerEvent(PointerKind.MOVE, tuple(event.pos), rel=tuple(event.rel), mods=m)
    if event.type == pygame.MOUSEWHEEL:
        pos = getattr(event, "pos", None)
        return PointerEvent(
            PointerKind.WHEEL, tuple(pos) if pos else (0, 0), wheel=float(event.y), mods=m
        )
    return None


class Gesture(Enum):
    """What a mouse drag does, by button (the camera scheme lives here, in one place)."""

    PICK = auto()  # left: pick a link / drag a link, a pin or a ring
    ORBIT = auto()
    PAN = auto()


def gesture_for(button: Button, mods: Mod) -> Gesture:
    """What a drag with ``button`` and ``mods`` does: left picks, middle or Shift pans, right
    orbits."""
    if button is Button.LEFT:
        return Gesture.PICK
    if button is Button.MIDDLE or Mod.SHIFT in mods:
        return Gesture.PAN
    return Gesture.ORBIT


MOUSE_HELP: tuple[tuple[str, str], ...] = (
    ("Left click", "pick a link (IK: the point P pins)"),
    ("Left drag on link", "IK: drag that point (Shift: keep it pinned)"),
    ("Left drag on pin", "move the pin's target (view plane)"),
    ("Left drag on ring", "turn the orientation target (Shift: 15 deg steps)"),
    ("Right drag", "orbit"),
    ("Middle / Shift+Right drag", "pan"),
    ("Wheel", "zoom"),
)


_MERGED: tuple[tuple[str, str, tuple[Action, ...]], ...] = (
    ("Tab / Shift+Tab", "select next / previous joint", (A.NEXT_JOINT, A.PREV_JOINT)),
    (
        "arrows, [ ]",
        "change the selected joint (Shift: fine steps)",
        (A.JOINT_INC, A.JOINT_DEC, A.JOINT_INC_FINE, A.JOINT_DEC_FINE),
    ),
    ("Ctrl+Z / Ctrl+Y", "undo / redo pose and pin edits", (A.UNDO, A.REDO)),
    ("+ / -", "IK damping x2 / /2", (A.DAMPING_UP, A.DAMPING_DOWN)),
    ("PageUp / PageDown", "IK time budget per frame x2 / /2",
     (A.IK_BUDGET_UP, A.IK_BUDGET_DOWN)),
    ("K / Shift+K", "add / delete keyframe at playhead", (A.ADD_KEYFRAME, A.DELETE_KEYFRAME)),
    (
        ", / .",
        "playhead -/+ 1/30 s (Shift: 1 s)",
        (A.SCRUB_BACK, A.SCRUB_FORWARD, A.SCRUB_BACK_COARSE, A.SCRUB_FORWARD_COARSE),
    ),
    ("Alt+, / Alt+.", "move the selected key earlier / later", (A.KEY_EARLIER, A.KEY_LATER)),
    ("N / B", "next / previous keyframe", (A.NEXT_KEY, A.PREV_KEY)),
    ("Ctrl+S / Ctrl+O", "save / load clip", (A.SAVE_CLIP, A.LOAD_CLIP)),
)


def help_rows(
    keymap: Iterable[Binding] = KEYMAP, without: Iterable[Action] = ()
) -> list[tuple[str, str, tuple[Action, ...]]]:
    """(keys, what, actions covered) for the help overlay, in keymap order; related actions
    share a row (the nine model keys, +/-, undo/redo...). Actions in ``without`` (keys that do
    nothing in this command, such as the servo keys in ``armik view``) are left out."""
    merged = {a: row for row in _MERGED for a in row[2]}
    labels: dict[Action, list[str]] = {}
    skip = set(without)
    for b in keymap:
        if not b.label.startswith("keypad") and b.action not in skip:
            labels.setdefault(b.action, []).append(b.label)
    out: list[tuple[str, str, tuple[Action, ...]]] = []
    done: set[Action] = set()
    for action, keys in labels.items():
        if action in done:
            continue
        if action in MODEL_ACTIONS:
            out.append(("1-9", "select model (1 planar2 ... 6 desk_arm, 7+ files)", MODEL_ACTIONS))
            done.update(MODEL_ACTIONS)
        elif action in merged:
            out.append(merged[action])
            done.update(merged[action][2])
        else:
            out.append((" / ".join(keys), action.description, (action,)))
            done.add(action)
    return out


def help_lines(
    keymap: Iterable[Binding] = KEYMAP, without: Iterable[Action] = ()
) -> list[tuple[str, str]]:
    """(keys, what) rows of the help overlay for every key binding (but ``without``)."""
    return [(k, w) for k, w, _ in help_rows(keymap, without)]

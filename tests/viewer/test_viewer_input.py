"""The one keymap: every reserved key of the project maps to its Action; help lists them all."""

from __future__ import annotations

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pygame
import pytest

from armik.viewer.input import (
    KEYMAP,
    MODEL_ACTIONS,
    Action,
    Button,
    Gesture,
    Mod,
    PointerKind,
    gesture_for,
    help_lines,
    help_rows,
    model_index,
    translate,
    translate_pointer,
)

S, C, A = pygame.KMOD_LSHIFT, pygame.KMOD_LCTRL, pygame.KMOD_LALT

# The reserved keys, as agreed in HELPERS.md (key, modifiers, action).
RESERVED = [
    (pygame.K_SPACE, 0, Action.TOGGLE_MODE),
    (pygame.K_TAB, 0, Action.NEXT_JOINT),
    (pygame.K_TAB, S, Action.PREV_JOINT),
    (pygame.K_RIGHT, 0, Action.JOINT_INC),
    (pygame.K_LEFT, 0, Action.JOINT_DEC),
    (pygame.K_UP, 0, Action.JOINT_INC),
    (pygame.K_DOWN, 0, Action.JOINT_DEC),
    (pygame.K_RIGHTBRACKET, 0, Action.JOINT_INC),
    (pygame.K_LEFTBRACKET, 0, Action.JOINT_DEC),
    (pygame.K_RIGHT, S, Action.JOINT_INC_FINE),
    (pygame.K_LEFTBRACKET, S, Action.JOINT_DEC_FINE),
    (pygame.K_p, 0, Action.ADD_PIN),
    (pygame.K_x, 0, Action.REMOVE_PIN),
    (pygame.K_DELETE, 0, Action.REMOVE_PIN),
    (pygame.K_c, 0, Action.CLEAR_PINS),
    (pygame.K_r, 0, Action.REST_POSE),
    (pygame.K_z, C, Action.UNDO),
    (pygame.K_y, C, Action.REDO),
    (pygame.K_h, 0, Action.HELP),
    (pygame.K_F1, 0, Action.HELP),
    (pygame.K_F12, 0, Action.SCREENSHOT),
    (pygame.K_ESCAPE, 0, Action.QUIT),
    (pygame.K_q, 0, Action.QUIT),
    (pygame.K_f, 0, Action.FRAME_MODEL),
    (pygame.K_HOME, 0, Action.RESET_VIEW),
    (pygame.K_EQUALS, S, Action.DAMPING_UP),  # "+" on a US keyboard
    (pygame.K_PLUS, 0, Action.DAMPING_UP),
    (pygame.K_KP_PLUS, 0, Action.DAMPING_UP),
    (pygame.K_MINUS, 0, Action.DAMPING_DOWN),
    (pygame.K_KP_MINUS, 0, Action.DAMPING_DOWN),
    (pygame.K_PAGEUP, 0, Action.IK_BUDGET_UP),
    (pygame.K_PAGEDOWN, 0, Action.IK_BUDGET_DOWN),
    (pygame.K_j, 0, Action.TOGGLE_AXES),
    (pygame.K_k, 0, Action.ADD_KEYFRAME),
    (pygame.K_k, S, Action.DELETE_KEYFRAME),
    (pygame.K_RETURN, 0, Action.PLAY_PAUSE),
    (pygame.K_o, 0, Action.TOGGLE_LOOP),
    (pygame.K_COMMA, 0, Action.SCRUB_BACK),
    (pygame.K_PERIOD, 0, Action.SCRUB_FORWARD),
    (pygame.K_COMMA, S, Action.SCRUB_BACK_COARSE),
    (pygame.K_PERIOD, S, Action.SCRUB_FORWARD_COARSE),
    (pygame.K_COMMA, A, Action.KEY_EARLIER),
    (pygame.K_PERIOD, A, Action.KEY_LATER),
    (pygame.K_n, 0, Action.NEXT_KEY),
    (pygame.K_b, 0, Action.PREV_KEY),
    (pygame.K_s, C, Action.SAVE_CLIP),
    (pygame.K_o, C, Action.LOAD_CLIP),
    (pygame.K_F9, 0, Action.TOGGLE_RECORDING),
    (pygame.K_v, 0, Action.CYCLE_SKIN),
    (pygame.K_t, 0, Action.TOGGLE_TORQUE),
    (pygame.K_e, 0, Action.EMERGENCY_STOP),
    (pygame.K_g, 0, Action.TOGGLE_FOLLOW),
] + [(getattr(pygame, f"K_{i}"), 0, MODEL_ACTIONS[i - 1]) for i in range(1, 10)]


def key(k, mod=0):
    return pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod, unicode="")


@pytest.mark.parametrize("k,mod,action", RESERVED)
def test_reserved_key_maps_to_its_action(k, mod, action):
    assert translate(key(k, mod)) is action


def test_every_action_has_a_binding_and_no_key_means_two_things():
    bound = {b.action for b in KEYMAP}
    assert bound == set(Action)
    seen = {}
    for b in KEYMAP:
        assert seen.setdefault((b.key, b.mods), b.action) is b.action, b


def test_modifiers_are_not_ignored_where_they_matter():
    assert translate(key(pygame.K_c, C)) is None  # Ctrl+C must not clear the pins
    assert translate(key(pygame.K_z)) is None  # plain Z is not undo
    assert translate(key(pygame.K_z, C | S)) is Action.REDO
    assert translate(key(pygame.K_q, S)) is Action.QUIT  # Shift alone is ignored if unbound
    assert translate(key(pygame.K_p, pygame.KMOD_CAPS)) is Action.ADD_PIN  # Caps Lock ignored
    assert translate(key(pygame.K_F2)) is None
    assert translate(pygame.event.Event(pygame.KEYUP, key=pygame.K_SPACE, mod=0)) is None
    # an explicit modifier state overrides the event's
    assert translate(key(pygame.K_TAB), mods=Mod.SHIFT) is Action.PREV_JOINT


def test_model_index():
    assert [model_index(a) for a in MODEL_ACTIONS] == list(range(9))
    assert model_index(Action.QUIT) is None


def test_help_covers_every_action_once():
    rows = help_rows()
    covered = [a for _, _, actions in rows for a in actions]
    assert sorted(covered, key=lambda a: a.name) == sorted(Action, key=lambda a: a.name)
    lines = dict(help_lines())
    assert lines["H / F1"] == Action.HELP.description
    assert lines["Esc / Q / Ctrl+Q"] == "quit"
    assert "1-9" in lines and len(rows) < 40  # fits the overlay in two columns


def test_pointer_events_and_the_camera_scheme():
    down = pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=3, pos=(10, 20))
    p = translate_pointer(down, pygame.KMOD_LSHIFT)
    assert p.kind is PointerKind.PRESS and p.button is Button.RIGHT and p.pos == (10, 20)
    assert gesture_for(p.button, p.mods) is Gesture.PAN
    assert gesture_for(Button.RIGHT, Mod.NONE) is Gesture.ORBIT
    assert gesture_for(Button.MIDDLE, Mod.NONE) is Gesture.PAN
    assert gesture_for(Button.LEFT, Mod.SHIFT) is Gesture.PICK
    move = translate_pointer(pygame.event.Event(pygame.MOUSEMOTION, pos=(5, 6), rel=(1, -2)))
    assert move.kind is PointerKind.MOVE and move.rel == (1, -2)
    wheel = translate_pointer(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=-1))
    assert wheel.kind is PointerKind.WHEEL and wheel.wheel == -1.0
    assert (
        translate_pointer(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=4, pos=(0, 0))) is None
    )
    assert translate_pointer(key(pygame.K_a)) is None

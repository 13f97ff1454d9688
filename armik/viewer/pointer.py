"""Mouse handling for the viewer window: the camera scheme, picking, direct drags, handles, hover.

The scheme (see :mod:`armik.viewer.input`): left press picks a link. In IK mode a left drag
moves what was pressed: a rotation ring turns the orientation target, a pin's target moves, and a
link gets a temporary pin at the pressed point that follows the cursor (removed on release, kept
as a pin with Shift). Drags move in the plane facing the camera, or in a planar chain's own plane.
Right-drag orbits, middle-drag or Shift+right-drag pans, the wheel zooms. Presses over the imgui
panel go to imgui.

The pointer's state (:class:`PointerState`) has one owner: the app holds it and only this module
changes it. The app is seen through :class:`PointerHost`, the few things a pointer needs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from armik.control.session import Mode, PosingSession, ray_plane
from armik.core.transforms import axis_angle_matrix
from armik.viewer.camera import Camera, Ray
from armik.viewer.handles import AXES, pick_ring, ring_angle, sweep
from armik.viewer.input import Button, Gesture, Mod, PointerEvent, PointerKind, gesture_for
from armik.viewer.picking import Hit, PickScene, pick_point
from armik.viewer.views import motion_normal

ORBIT_RAD_PER_PX = 0.008
#: A planar chain is dragged in its own plane unless the view is this close to edge-on
#: (|normal . forward| below it); then in the plane facing the camera.
PLANE_MIN_COS = 0.2


@dataclass
class RingDrag:
    """A rotation ring being dragged: which orientation task, about which world axis, the
    task when the drag began, and the angle swept so far [rad]."""

    orient: int
    axis: np.ndarray
    start: Any  # the Orient / Aim when the drag began
    last_angle: float
    total: float = 0.0


@dataclass
class PointerState:
    """Everything the mouse leaves behind: where it is, what the held button does, what it
    hovers (the link and the surface point a click would pick), a pending direct drag (a press
    on a link, begun on the first move) and a ring drag."""

    pos: tuple[int, int] = (0, 0)
    gesture: Gesture | None = None
    hover_link: str | None = None
    hover_point: np.ndarray | None = None  # world [m]
    dirty: bool = False
    pending: Hit | None = None
    keep: bool = False  # Shift at the press: the direct drag's pin stays
    ring: RingDrag | None = None
    _plane: tuple[Any, np.ndarray | None] | None = None  # (model, motion normal)

    def plane_normal(self, model: Any) -> np.ndarray | None:
        """The model's motion-plane normal (world), cached per model; None if not planar."""
        if self._plane is None or self._plane[0] is not model:
            self._plane = (model, motion_normal(model))
        return self._plane[1]


class PickExtension(Protocol):
    """An extension that can be picked (a skin): ``pick(ray, ctx)`` -> a hit or None."""

    def pick(self, ray: Ray, ctx: Any) -> Any:
        """The nearest hit along ``ray``, or None."""


class PointerHost(Protocol):
    """What the pointer needs from the viewer (the app implements it)."""

    session: PosingSession
    size: tuple[int, int]
    pointer: PointerState
    pick_scene: PickScene
    ctx: Any
    ui: Any
    clock: Callable[[], float]
    times: Any

    @property
    def extensions(self) -> Sequence[Any]:
        """The viewer's extensions, in order (a skin can be picked)."""

    @property
    def camera(self) -> Camera:
        """The camera of the 3-D view."""

    @camera.setter
    def camera(self, cam: Camera) -> None: ...


def drag_normal(host: PointerHost) -> np.ndarray:
    """The drag plane's normal: a planar chain's own plane (all joint axes parallel) unless it
    is seen nearly edge-on, else the camera's view direction."""
    forward = host.camera.forward
    n = host.pointer.plane_normal(host.session.model)
    if n is not None and abs(float(n @ forward)) >= PLANE_MIN_COS:
        return n
    return forward


def handle_centre(session: PosingSession) -> tuple[int, np.ndarray] | None:
    """(orientation task index, centre [m]) of the rotation handle shown now: the orientation
    task on the selected pin's link, about that pin's target; None if there is none."""
    i = session.selected_pin
    if i is None or i >= len(session.pins):
        return None
    pin = session.pins[i]
    k = session.orient_index(pin.link)
    return None if k is None else (k, np.asarray(pin.target, dtype=np.float64))


def _press(host: PointerHost, p: PointerEvent, x: float, y: float) -> None:
    s, st = host.session, host.pointer
    cam = host.camera
    ray = cam.pick_ray(x, y, host.size)
    if s.mode is Mode.IK:
        handle = handle_centre(s)
        if handle is not None:
            k, centre = handle
            axis_i = pick_ring(cam, host.size, centre, x, y)
            if axis_i is not None:
                a0 = ring_angle(cam, host.size, centre, AXES[axis_i], x, y)
                if a0 is not None:
                    st.ring = RingDrag(k, AXES[axis_i].copy(), s.orients[k], a0)
                    s.end_edit()
                    return
        if s.pins:
            targets = [np.asarray(pin.target, dtype=np.float64) for pin in s.pins]
            i = pick_point(targets, x, y, cam, host.size)
            if i is not None:
                n = drag_normal(host)
                grab = ray_plane(ray.origin, ray.direction, np.asarray(s.pins[i].target), n)
                s.begin_drag(i, n, grab)
                return
    t0 = host.clock()
    hit = pick_nearest(host, ray)
    host.times.pick += host.clock() - t0
    if hit is None:
        s.set_pick(None)
        s.selected_pin = None
        return
    s.set_pick(hit.link, hit.point_link, hit.point_world)
    if s.mode is Mode.IK:
        st.pending = hit  # a drag from here moves the link; a click only picks it
        st.keep = Mod.SHIFT in p.mods


def _turn_ring(host: PointerHost, p: PointerEvent, x: float, y: float) -> None:
    s, ring = host.session, host.pointer.ring
    assert ring is not None
    handle = handle_centre(s)
    if handle is None or ring.orient >= len(s.orients):
        host.pointer.ring = None
        return
    angle = ring_angle(host.camera, host.size, handle[1], ring.axis, x, y)
    if angle is None:
        return
    ring.total += sweep(ring.last_angle, angle)
    ring.last_angle = angle
    turn = sweep(0.0, ring.total, snap=Mod.SHIFT in p.mods) if Mod.SHIFT in p.mods else ring.total
    s.turn_orient(ring.orient, axis_angle_matrix(ring.axis, turn), start=ring.start,
                  key=("ring", ring.orient))


def handle_pointer(host: PointerHost, p: PointerEvent) -> None:
    """One mouse event: the camera gestures, picking, direct drags, pin drags and rings."""
    s, st = host.session, host.pointer
    st.pos = p.pos
    x, y = p.pos[0] + 0.5, p.pos[1] + 0.5
    if p.kind is PointerKind.PRESS and p.button is not None:  # a press always has its button
        if st.gesture is None and (host.ui.covers(p.pos) or host.ui.wants_mouse()):
            return
        st.gesture = gesture_for(p.button, p.mods)
        if st.gesture is Gesture.PICK:
            _press(host, p, x, y)
    elif p.kind is PointerKind.MOVE:
        dx, dy = p.rel
        if st.gesture is Gesture.ORBIT:
            host.camera = host.camera.orbit(-dx * ORBIT_RAD_PER_PX, dy * ORBIT_RAD_PER_PX)
        elif st.gesture is Gesture.PAN:
            host.camera = host.camera.pan(dx, dy, host.size)
        elif st.gesture is Gesture.PICK:
            if st.ring is not None:
                _turn_ring(host, p, x, y)
                return
            if st.pending is not None and s.mode is Mode.IK and s.drag is None:
                hit, st.pending = st.pending, None
                n = drag_normal(host)
                s.begin_direct_drag(hit.link, hit.point_link, n)
            if s.drag is not None:
                ray = host.camera.pick_ray(x, y, host.size)
                s.drag_ray(ray.origin, ray.direction)
        else:
            st.dirty = True
    elif p.kind is PointerKind.RELEASE:
        if p.button is Button.LEFT:
            if s.drag is not None:
                s.end_drag(keep=st.keep or Mod.SHIFT in p.mods)
            if st.ring is not None:
                st.ring = None
                s.end_edit()
            st.pending = None
            st.keep = False
        st.gesture = None
        st.dirty = True
    elif p.kind is PointerKind.WHEEL:
        if not host.ui.covers(st.pos):
            host.camera = host.camera.zoom(p.wheel)


def update_hover(host: PointerHost) -> None:
    """Ray-cast the mouse position once per frame (after it moved) for the hover tint and the
    point a click would pick."""
    st = host.pointer
    if not st.dirty or st.gesture is not None:
        return
    st.dirty = False
    if host.ui.covers(st.pos):
        st.hover_link, st.hover_point = None, None
        return
    ray = host.camera.pick_ray(st.pos[0] + 0.5, st.pos[1] + 0.5, host.size)
    hit = pick_nearest(host, ray)
    st.hover_link = None if hit is None else hit.link
    st.hover_point = None if hit is None else np.asarray(hit.point_world, dtype=np.float64)


def pick_nearest(host: PointerHost, ray: Ray) -> Any:
    """The nearest hit along ``ray``: the model's primitives, or anything an extension draws
    over them and can pick (a skin: its hit names the link its vertex is weighted to most).
    Every hit has ``link``, ``t`` [m], ``point_world`` and ``point_link``."""
    s = host.session
    hit = host.pick_scene.pick(ray, s.poses())
    for ext in host.extensions:
        pick = getattr(ext, "pick", None)
        other = pick(ray, host.ctx) if pick is not None else None
        if other is not None and (hit is None or other.t < hit.t):
            hit = other
    return hit


def remove_pin_under(host: PointerHost) -> bool:
    """Remove the pin whose target or point is under the cursor (else the selected one)."""
    s, st = host.session, host.pointer
    x, y = st.pos[0] + 0.5, st.pos[1] + 0.5
    targets = [p.target for p in s.pins]
    points = list(s.pin_points_world())
    i = pick_point(targets + points, x, y, host.camera, host.size)
    if i is not None:
        i %= len(s.pins)
    return s.remove_pin(i)


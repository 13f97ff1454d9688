"""The posing session: model, q, mode, pins, selection, drag and undo -- with no window.

Everything the viewer does to a pose goes through :class:`PosingSession`, so tests (and other
front ends) can drive it without pygame. Units: q in the model's layout ([rad], [m]); pins'
points in their link's frame [m], targets in the world frame [m]. The session never reads the
clock: the caller runs :meth:`PosingSession.step` once per frame.

Undo covers pose changes (sliders, keys, rest) and pin edits (add, remove, clear, drag); a
continuous edit (a slider drag, a pin drag) is one undo step. Switching models resets q to rest
and clears pins, selection and history.

The pin rule: a pin's target only moves when the user moves it (a drag, a rotation handle). Any
other change of the pose -- an FK slider or key, R (rest), a clip, follow mode -- re-targets
every pin and orientation task to where its point (its link) is in the new pose, so the next IK
frame keeps that pose instead of undoing the edit.

Solving keeps up with the pointer: each frame (:meth:`PosingSession.step` with the caller's
clock) iterates damped least-squares steps until the pose has converged or the frame's time
budget (:attr:`PosingSession.budget_s`) is spent, so the pose a drag produces does not depend on
the frame rate. On a model with stiff joints, after a change each step first pulls q toward the
pose the drag began at (stiff joints most) until that pull and the tasks balance; the targets
alone then converge exactly. A step aims each pin at most :attr:`PosingSession.reach` (5 % of
the model's size) toward its target, so a target that jumped far in one frame (a slow host
batching pointer moves) is followed along the straight line, as a fast host's small per-frame
moves are, and settles at the same pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

import armik
from armik.control.entries import FINE, QEntry, entry_for_link, project, q_entries
from armik.control.history import History
from armik.core.checks import MAX_LENGTH
from armik.errors import ArmikError

DEFAULT_DAMPING = 1e-3  # [m^2], the constant part of the DLS damping
POSE_TOL = 1e-6  # [m] / [rad]: a settled pose meets every target this closely
DAMPING_RANGE = (1e-7, 1.0)
STEPS_RANGE = (1, 64)
DEFAULT_BUDGET_S = 0.004  # [s] of IK per frame
BUDGET_RANGE = (0.0005, 0.064)  # [s]
MAX_FRAME_STEPS = 400  # IK steps in one frame at most, whatever the clock says
STEP_TOL = 1e-9  # [rad] / [m]: a step moving no q entry by more than this has converged
TASK_TOL = 1e-6  # [m] / [rad]: every task this close to its target has converged too (a target
#                  at a singular pose, e.g. a chain stretched straight, is approached sublinearly)
NEAR_STEP = 1e-5  # [rad] / [m]: steps at most this small check TASK_TOL
POSTURE_WEIGHT = 0.2  # per step, times stiffness / max stiffness: the pull toward the drag's
#                       start pose while the user moves something (models with stiff joints)
RELAX_TOL = 1e-4  # [rad] / [m]: the pull and the tasks have balanced when a step moves less
RELAX_STEPS = 60  # steps with the pull after a change at most
REACH_FRACTION = 0.05  # of the model's size (the rest pose's link span): the farthest one step
#                        aims a pin's point; a target farther away is approached along the
#                        straight line to it (the way a fast host's small per-frame moves go)
MIN_SPAN = 0.05  # [m]: the size of a model whose link origins all sit closer together

OrientTask = armik.Orient | armik.Aim


class Mode(Enum):
    """How a drag moves the model: forward kinematics (joint by joint) or IK (pins)."""
    FK = "fk"
    IK = "ik"

    @property
    def label(self) -> str:
        """The mode as shown on screen ("FK", "IK")."""
        return self.value.upper()


@dataclass(frozen=True)
class Snapshot:
    """What undo restores."""

    q: tuple[float, ...]
    pins: tuple[armik.Pin, ...]
    orients: tuple[OrientTask, ...] = ()


@dataclass(frozen=True)
class Pick:
    """The last picked surface point: link, point in the link frame and in the world [m]."""

    link: str
    point_link: tuple[float, float, float]
    point_world: tuple[float, float, float]


@dataclass(frozen=True)
class Drag:
    """A pin drag: the target moves in the plane through ``plane_point`` with ``normal``;
    ``offset`` keeps the grab point's offset from the target (so the pin does not jump)."""

    pin: int
    plane_point: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    temporary: bool = False  # a direct drag's pin: removed on release unless kept
    q_start: np.ndarray | None = None  # the pose when the drag began (the posture's reference)


def ray_plane(
    origin: np.ndarray, direction: np.ndarray, point: np.ndarray, normal: np.ndarray
) -> np.ndarray | None:
    """Where the ray ``origin + t direction`` (t >= 0) meets the plane; None if it does not."""
    o, d = np.asarray(origin, np.float64), np.asarray(direction, np.float64)
    n = np.asarray(normal, np.float64)
    denom = float(d @ n)
    if abs(denom) < 1e-12:
        return None
    t = float((np.asarray(point, np.float64) - o) @ n) / denom
    if t < 0.0 or not math.isfinite(t):
        return None
    return o + t * d


def _vec(v: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


def settle(model: armik.Model, tasks: Sequence[Any], q: Any) -> armik.IKResult:
    """The posing session's full solve: ``armik.solve_ik`` from ``q`` with the session's
    tolerance (:data:`POSE_TOL`) and the solver's defaults otherwise."""
    return armik.solve_ik(model, list(tasks), q, tol=POSE_TOL)


class PosingSession:
    """State of one posing session over a list of models: ``armik.Model`` objects, or names /
    paths for ``armik.load_model``, loaded when first selected."""

    def __init__(
        self,
        models: Sequence[Any],
        *,
        index: int = 0,
        damping: float = DEFAULT_DAMPING,
        steps_per_frame: int = 1,
        budget_s: float = DEFAULT_BUDGET_S,
        history_limit: int = 200,
    ) -> None:
        if not models:
            raise ArmikError("no model to pose; give a built-in model name or a model file")
        self.models: list[Any] = list(models)
        self.mode = Mode.FK
        self.damping = float(damping)
        self.steps_per_frame = int(steps_per_frame)
        self.budget_s = float(budget_s)
        self.posture_weight = POSTURE_WEIGHT
        self.last_steps = 0  # IK steps run in the last frame
        self.converged = True  # the last frame's IK converged (or there was nothing to do)
        self.history: History[Snapshot] = History(history_limit)
        self._set_model_state(index)

    # ------------------------------------------------------------------ model
    def model_names(self) -> list[str]:
        """Names for the model menu (file stems for models not loaded yet)."""
        out = []
        for m in self.models:
            out.append(Path(m).stem if isinstance(m, (str, Path)) else str(m.name))
        return out

    def _resolve(self, index: int) -> Any:
        m = self.models[index]
        if isinstance(m, (str, Path)):
            m = self.models[index] = armik.load_model(str(m))
        return m

    def _set_model_state(self, index: int) -> None:
        model = self._resolve(index)
        self.model_index = index
        self.model = model
        self.entries: tuple[QEntry, ...] = q_entries(self.model)
        self.q = np.asarray(self.model.rest_pose(), dtype=np.float64).copy()
        self._poses_key: bytes | None = None  # the q of the cached poses (this model's)
        self._poses: dict[str, np.ndarray] = {}
        self.pins: list[armik.Pin] = []
        self.orients: list[OrientTask] = []  # Orient / Aim tasks on pinned links
        self._settled: bytes | None = None  # the (q, tasks) key the IK last converged at
        self._last_key: bytes | None = None  # the (q, tasks) key at the end of the last frame
        self._relaxing = False  # steps carry the posture pull (the user moved something)
        self._relax_left = 0
        self._reference: np.ndarray | None = None  # the pull's reference without a drag
        self._far = True  # a pin may be farther than one step's reach from its target
        at_rest = np.array([T[:3, 3] for T in self.model.forward(self.q).values()])
        span = float(np.linalg.norm(np.ptp(at_rest, axis=0))) if len(at_rest) else 0.0
        self.reach = REACH_FRACTION * max(span, MIN_SPAN)  # [m] one step aims at most this far
        self.selected_pin: int | None = None
        self.selected_link: str | None = None
        self.selected: int = 0  # position in self.entries
        self.pick: Pick | None = None
        self.drag: Drag | None = None
        self.history.clear()

    def select_model(self, index: int) -> bool:
        """Switch to ``self.models[index]`` (q at rest, pins and history cleared); False if no
        such model. Selecting the current model does nothing. A model given by name or path is
        loaded now (its ArmikError propagates, and the session stays as it was)."""
        if not 0 <= index < len(self.models):
            return False
        if index != self.model_index:
            self._set_model_state(index)
        return True

    def add_model(self, model: Any) -> int:
        """Add ``model`` to the models the session can switch to; returns its index."""
        self.models.append(model)
        return len(self.models) - 1

    # ------------------------------------------------------------------ undo
    def snapshot(self) -> Snapshot:
        """The pose and pins now, as an immutable undo state."""
        return Snapshot(tuple(float(v) for v in self.q), tuple(self.pins), tuple(self.orients))

    def _restore(self, s: Snapshot) -> None:
        self.q = np.asarray(s.q, dtype=np.float64)
        self.pins = list(s.pins)
        self.orients = list(s.orients)
        self.drag = None
        if self.selected_pin is not None and self.selected_pin >= len(self.pins):
            self.selected_pin = None

    def _checkpoint(self, key: Any = None) -> None:
        self.history.checkpoint(self.snapshot(), key)

    def end_edit(self) -> None:
        """End a continuous edit (slider released): the next change is a new undo step."""
        self.history.close()

    def undo(self) -> bool:
        """Go back one edit; False if there is nothing to undo."""
        s = self.history.undo(self.snapshot())
        if s is None:
            return False
        self._restore(s)
        return True

    def redo(self) -> bool:
        """Go forward one undone edit; False if there is nothing to redo."""
        s = self.history.redo(self.snapshot())
        if s is None:
            return False
        self._restore(s)
        return True

    # ------------------------------------------------------------------ mode
    def toggle_mode(self) -> Mode:
        """Switch between FK and IK (ending any drag); returns the new mode."""
        self.mode = Mode.IK if self.mode is Mode.FK else Mode.FK
        self.drag = None
        return self.mode

    # ------------------------------------------------------------------ FK editing
    def selected_entry(self) -> QEntry | None:
        """The selected joint entry, or None for a model without moving joints."""
        return self.entries[self.selected] if self.entries else None

    def select_entry(self, step: int) -> QEntry | None:
        """Move the joint selection by ``step`` entries (wrapping)."""
        if not self.entries:
            return None
        self.selected = (self.selected + step) % len(self.entries)
        return self.entries[self.selected]

    def set_entry(self, pos: int, value: float, *, key: Any = None) -> float:
        """Set entry ``pos`` (position in :attr:`entries`) to ``value``, kept within its range;
        ``key`` coalesces a continuous edit into one undo step. Returns the value set."""
        e = self.entries[pos]
        v = e.clamp(float(value))
        if v != self.q[e.index]:
            self._checkpoint(key)
            self.q = self.q.copy()
            self.q[e.index] = v
            self.retarget()
        return v

    def nudge(self, direction: int, *, fine: bool = False, key: Any = None) -> float | None:
        """Step the selected entry up (+1) or down (-1) by one key step (fine: a tenth).
        Each nudge is its own undo step, unless they share a ``key`` (one held key's repeats:
        one undo step for the whole hold)."""
        e = self.selected_entry()
        if e is None:
            return None
        step = e.step * (FINE if fine else 1.0)
        if key is None:
            self.history.close()
        return self.set_entry(self.selected, float(self.q[e.index]) + direction * step,
                              key=None if key is None else ("nudge", key))

    def set_q(self, q: Sequence[float] | np.ndarray, *, record: bool = True) -> None:
        """Replace the whole pose (projected into the limits); ``record`` makes it undoable."""
        arr = np.asarray(q, dtype=np.float64).reshape(self.model.dof)
        if not np.all(np.isfinite(arr)):
            raise ArmikError(f"pose for '{self.model.name}' contains NaN or inf: {arr.tolist()}")
        if record:
            self.history.close()
            self._checkpoint()
        self.q = project(self.entries, arr)
        self.retarget()

    def rest(self) -> None:
        """Put the model in its rest pose (one undo step)."""
        self.set_q(self.model.rest_pose())

    # ------------------------------------------------------------------ picking and pins
    def set_pick(
        self, link: str | None, point_link: Any = None, point_world: Any = None
    ) -> Pick | None:
        """Record a pick (None: clicked on nothing). Selects the link and, for FK editing, the
        joint that moves it."""
        if link is None:
            self.pick = None
            self.selected_link = None
            return None
        self.pick = Pick(link, _vec(point_link), _vec(point_world))
        self.selected_link = link
        pos = entry_for_link(self.model, self.entries, link)
        if pos is not None:
            self.selected = pos
        return self.pick

    def poses(self) -> dict[str, np.ndarray]:
        """World transform of every link at the current q, computed once per (model, q): the
        renderer, picking, pins and extensions all ask for it each frame. Do not modify it."""
        key = self.q.tobytes()
        if self._poses_key != key:
            self._poses = self.model.forward(self.q)
            self._poses_key = key
        return self._poses

    def point_world(self, link: str, point_link: Any) -> np.ndarray:
        """World position [m] of ``point_link`` [m] (in the frame of ``link``) at this pose."""
        T = self.poses()[link]
        return T[:3, :3] @ np.asarray(point_link, np.float64) + T[:3, 3]

    def add_pin(self, link: str | None = None, point: Any = None, target: Any = None) -> int:
        """Add a pin at ``link`` / ``point`` (default: the last pick) with ``target`` (default:
        where that point is now, so nothing moves). Returns its index; raises if nothing is
        picked."""
        if link is None:
            if self.pick is None:
                raise ArmikError("no point picked: left-click a link first, then press P")
            link, point = self.pick.link, self.pick.point_link
        p = _vec(point if point is not None else (0.0, 0.0, 0.0))
        tgt = _vec(target) if target is not None else _vec(self.point_world(link, p))
        self.history.close()
        self._checkpoint()
        self.pins.append(armik.Pin(link, p, tgt))
        self.selected_pin = len(self.pins) - 1
        return self.selected_pin

    def remove_pin(self, index: int | None = None) -> bool:
        """Remove pin ``index`` (default: the selected one), and the orientation task of its
        link when no other pin is left on that link. False if there is none."""
        i = self.selected_pin if index is None else index
        if i is None or not 0 <= i < len(self.pins):
            return False
        self.history.close()
        self._checkpoint()
        self._drop_pin(i)
        return True

    def _drop_pin(self, i: int) -> None:
        link = self.pins[i].link
        del self.pins[i]
        if not any(p.link == link for p in self.pins):
            self.orients = [o for o in self.orients if o.link != link]
        self.drag = None
        self.selected_pin = None if not self.pins else min(i, len(self.pins) - 1)

    def clear_pins(self) -> bool:
        """Remove every pin and orientation task (one undo step); False if there was none."""
        if not self.pins and not self.orients:
            return False
        self.history.close()
        self._checkpoint()
        self.pins = []
        self.orients = []
        self.selected_pin = None
        self.drag = None
        return True

    # ------------------------------------------------------------------ orientation
    def link_rotation(self, link: str) -> np.ndarray:
        """World rotation (3x3) of ``link``'s frame at this pose."""
        return np.array(self.poses()[link][:3, :3])

    def orient_index(self, link: str) -> int | None:
        """Position in :attr:`orients` of ``link``'s orientation task, or None."""
        return next((k for k, o in enumerate(self.orients) if o.link == link), None)

    def _pin_on(self, link: str) -> None:
        """Make sure ``link`` has a pin (at the last pick if it is on that link, else at its
        origin); no undo checkpoint (the caller took one)."""
        if any(p.link == link for p in self.pins):
            return
        point = (
            self.pick.point_link
            if self.pick is not None and self.pick.link == link
            else (0.0, 0.0, 0.0)
        )
        self.pins.append(armik.Pin(link, point, _vec(self.point_world(link, point))))
        self.selected_pin = len(self.pins) - 1

    def _set_orient(self, task: OrientTask) -> int:
        k = self.orient_index(task.link)
        if k is None:
            self.orients.append(task)
            return len(self.orients) - 1
        self.orients[k] = task
        return k

    def _picked_link(self, what: str) -> str:
        if self.pick is None:
            raise ArmikError(f"no link picked: left-click a link first, then press {what}")
        return self.pick.link

    def add_orient(self, link: str | None = None) -> int:
        """Hold ``link``'s (default: the picked link's) orientation where it is now
        (:class:`armik.Orient`), and its point with a pin if it has none. Returns the index
        in :attr:`orients`; one undo step."""
        link = self._picked_link("L") if link is None else link
        self.history.close()
        self._checkpoint()
        self._pin_on(link)
        return self._set_orient(armik.Orient(link, self.link_rotation(link)))

    def aim_axis(self, link: str, point_link: Any = None) -> np.ndarray:
        """The link-frame axis an aim on ``link`` holds: the direction of the bone into the
        link (from its parent link's origin to its own: a gripper's approach, a hand's
        pointing), else the direction to ``point_link`` [m], else the link axis closest to
        the vertical. A unit vector."""
        poses = self.poses()
        T = poses[link]
        joint = next((j for j in self.model.joints if j.child == link), None)
        candidates = []
        if joint is not None:
            candidates.append(T[:3, :3].T @ (T[:3, 3] - poses[joint.parent][:3, 3]))
        if point_link is not None:
            candidates.append(np.asarray(point_link, np.float64))
        for v in candidates:
            n = float(np.linalg.norm(v))
            if n > 1e-6:
                return np.asarray(v / n, dtype=np.float64)
        k = int(np.argmax(np.abs(T[2, :3])))  # the world z component of each link axis
        return np.eye(3)[k]

    def add_aim(
        self, link: str | None = None, axis: Any = None, direction: Any = None
    ) -> int:
        """Keep one axis of ``link`` (default: the picked link; axis: :meth:`aim_axis` of the
        picked point) pointing along ``direction`` (default: where it points now), free to
        turn about it (:class:`armik.Aim`); pins the point too if the link has no pin. Returns
        the index in :attr:`orients`; one undo step."""
        if link is None:
            link = self._picked_link("A")
            if axis is None:
                axis = self.aim_axis(link, self.pick.point_link if self.pick else None)
        if axis is None:
            axis = self.aim_axis(link)
        a = np.asarray(axis, np.float64)
        d = self.link_rotation(link) @ a if direction is None else np.asarray(direction, float)
        self.history.close()
        self._checkpoint()
        self._pin_on(link)
        return self._set_orient(armik.Aim(link, a, d))

    def turn_orient(self, index: int, rotation: Any, *, start: OrientTask | None = None,
                    key: Any = None) -> OrientTask:
        """Turn orientation task ``index``'s target by the world rotation ``rotation`` (3x3),
        applied to ``start`` (default: the task as it is); ``key`` makes a continuous turn one
        undo step. Returns the new task."""
        R = np.asarray(rotation, np.float64)
        base = self.orients[index] if start is None else start
        self._checkpoint(key)
        if isinstance(base, armik.Aim):
            task: OrientTask = armik.Aim(base.link, base.axis, R @ np.asarray(base.direction),
                                         base.weight)
        else:
            task = armik.Orient(base.link, R @ base.rotation, base.weight)
        self.orients[index] = task
        return task

    def orient_errors(self) -> np.ndarray:
        """The angle [rad] between each orientation task's target and its link now."""
        out = []
        for o in self.orients:
            R = self.link_rotation(o.link)
            if isinstance(o, armik.Aim):
                u = R @ np.asarray(o.axis)
                c = float(np.clip(u @ np.asarray(o.direction), -1.0, 1.0))
                out.append(math.acos(c))
            else:
                c = float(np.clip((np.trace(o.rotation @ R.T) - 1.0) / 2.0, -1.0, 1.0))
                out.append(math.acos(c))
        return np.asarray(out, dtype=np.float64)

    # ------------------------------------------------------------------ the pin rule
    def retarget(self) -> None:
        """Move every pin's target to where its point is now and every orientation target to
        its link's orientation now (the pose was changed by something other than the IK: an
        FK edit, R, a clip); nothing for the IK to undo. No undo step of its own."""
        if not self.pins and not self.orients:
            return
        self.pins = [
            armik.Pin(p.link, p.point, _vec(self.point_world(p.link, p.point)), p.weight)
            for p in self.pins
        ]
        new: list[OrientTask] = []
        for o in self.orients:
            R = self.link_rotation(o.link)
            if isinstance(o, armik.Aim):
                new.append(armik.Aim(o.link, o.axis, R @ np.asarray(o.axis), o.weight))
            else:
                new.append(armik.Orient(o.link, R, o.weight))
        self.orients = new
        self.drag = None

    def pin_points_world(self) -> np.ndarray:
        """Where each pinned point is now (N x 3) [m]."""
        poses = self.poses()
        return np.array(
            [poses[p.link][:3, :3] @ np.asarray(p.point) + poses[p.link][:3, 3] for p in self.pins]
        ).reshape(-1, 3)

    def pin_errors(self) -> np.ndarray:
        """|point - target| per pin [m]."""
        if not self.pins:
            return np.zeros(0)
        tg = np.array([p.target for p in self.pins])
        return np.linalg.norm(self.pin_points_world() - tg, axis=1)

    def residual(self) -> float:
        """The largest pin error [m] (0 without pins)."""
        e = self.pin_errors()
        return float(e.max()) if len(e) else 0.0

    # ------------------------------------------------------------------ dragging
    def begin_drag(self, index: int, normal: Any, grab_world: Any = None) -> Drag:
        """Start moving pin ``index``'s target in the plane through it with ``normal`` (the
        camera's view direction, or a planar chain's plane normal). ``grab_world`` is where
        the cursor ray met that plane."""
        self.history.close()
        self._checkpoint(("drag", index))
        return self._start_drag(index, normal, grab_world, temporary=False)

    def _start_drag(self, index: int, normal: Any, grab_world: Any, *, temporary: bool
                    ) -> Drag:
        pin = self.pins[index]
        target = np.asarray(pin.target, np.float64)
        n = np.asarray(normal, np.float64)
        n = n / np.linalg.norm(n)
        grab = target if grab_world is None else np.asarray(grab_world, np.float64)
        offset = target - grab
        offset = offset - (offset @ n) * n
        self.selected_pin = index
        self.drag = Drag(index, target.copy(), n, offset, temporary, self.q.copy())
        return self.drag

    def begin_direct_drag(self, link: str, point_link: Any, normal: Any) -> Drag:
        """Press on a link in IK mode: a temporary pin at ``point_link`` (link frame [m])
        follows the cursor in the plane through it with ``normal`` until :meth:`end_drag`
        (which removes it, or keeps it as a pin). The whole drag is one undo step."""
        self.history.close()
        self._checkpoint(("direct", link))
        p = _vec(point_link)
        self.pins.append(armik.Pin(link, p, _vec(self.point_world(link, p))))
        return self._start_drag(len(self.pins) - 1, normal, None, temporary=True)

    def drag_ray(self, origin: Any, direction: Any) -> np.ndarray | None:
        """Move the dragged pin's target to where the cursor ray meets the drag plane."""
        d = self.drag
        if d is None:
            return None
        hit = ray_plane(origin, direction, d.plane_point, d.normal)
        if hit is None:
            return None
        target = hit + d.offset
        if not np.all(np.abs(target) <= MAX_LENGTH):
            return None  # a ray almost parallel to the plane: no usable target, keep the last
        pin = self.pins[d.pin]
        self.pins[d.pin] = armik.Pin(pin.link, pin.point, target, pin.weight)
        return target

    def end_drag(self, *, keep: bool = False) -> None:
        """End the drag in progress; the whole drag is one undo step. A direct drag's
        temporary pin goes away unless ``keep`` (Shift held), which makes it a pin."""
        d = self.drag
        self.drag = None
        if d is not None and d.temporary and not keep and d.pin < len(self.pins):
            self._drop_pin(d.pin)
            self.selected_pin = None
        self.history.close()

    # ------------------------------------------------------------------ IK
    def scale_damping(self, factor: float) -> float:
        """Multiply the IK damping by ``factor`` (within DAMPING_RANGE); returns the new one."""
        lo, hi = DAMPING_RANGE
        self.damping = min(hi, max(lo, self.damping * factor))
        return self.damping

    def change_steps(self, delta: int) -> int:
        """Change the IK steps per frame by ``delta`` (within STEPS_RANGE); returns the count."""
        lo, hi = STEPS_RANGE
        self.steps_per_frame = min(hi, max(lo, self.steps_per_frame + delta))
        return self.steps_per_frame

    def settle(self, tasks: Sequence[Any] = ()) -> armik.IKResult:
        """Solve the session's pins and ``tasks`` (Orient, Aim, Posture...) to tolerance from
        the current q, and keep the result as q (one undo step). ``armik pose`` runs exactly
        this, so a scripted pose is the pose the session settles to."""
        all_tasks = [*self.pins, *tasks]
        self._checkpoint(("settle", len(all_tasks)))
        res = settle(self.model, all_tasks, self.q)
        self.q = np.asarray(res.q, dtype=np.float64)
        return res

    def change_budget(self, factor: float) -> float:
        """Multiply the IK time budget per frame by ``factor`` (within BUDGET_RANGE); returns
        the new budget [s]."""
        lo, hi = BUDGET_RANGE
        self.budget_s = min(hi, max(lo, self.budget_s * factor))
        return self.budget_s

    def _relax_weights(self) -> np.ndarray:
        stiff = np.asarray(self.model.stiffness, dtype=np.float64)
        return stiff / max(float(stiff.max(initial=0.0)), 1e-12)

    def tasks(self) -> list[Any]:
        """The IK tasks of a frame: every pin, then every orientation task."""
        return [*self.pins, *self.orients]

    def _task_key(self) -> bytes:
        parts = [self.q.tobytes()]
        for p in self.pins:
            parts.append(np.asarray([*p.point, *p.target, p.weight]).tobytes())
        for o in self.orients:
            v = o.direction if isinstance(o, armik.Aim) else o.rotation.ravel()
            parts.append(o.link.encode() + np.asarray(v, np.float64).tobytes())
        return b"|".join(parts)

    def _reach_tasks(self, q: np.ndarray) -> tuple[list[Any], bool]:
        """The tasks one step from ``q`` aims at: each pin farther than :attr:`reach` from its
        target aims at the point that far along the straight line to it instead. True when
        some pin was that far.

        Why: a target that jumps a long way in one frame (a slow host batches many pointer
        moves into one frame; the humanoid's hand 36 cm in one go) would otherwise get a few
        long linearised steps from a far error. They drag pinned feet tens of mm away and throw
        the arm to its limits (the elbow straight at its 0 limit, the shoulder at its stop,
        where the limit's active set keeps it); the figure then reaches by tilting its floating
        pelvis, which no posture pull holds, and converges leaning 36 deg -- a pose a fast host,
        whose frames each move the target a little, never goes near."""
        poses = self.model.forward(q)
        out: list[Any] = []
        far = False
        for p in self.pins:
            T = poses[p.link]
            at = T[:3, :3] @ np.asarray(p.point, np.float64) + T[:3, 3]
            e = np.asarray(p.target, np.float64) - at
            n = float(np.linalg.norm(e))
            if n > self.reach:
                p = armik.Pin(p.link, p.point, at + e * (self.reach / n), p.weight)
                far = True
            out.append(p)
        return [*out, *self.orients], far

    def _tasks_met(self, q: np.ndarray) -> bool:
        """Whether every task is within TASK_TOL of its target at ``q``."""
        saved, self.q = self.q, q
        try:
            errors = np.concatenate([self.pin_errors(), self.orient_errors()])
        finally:
            self.q = saved
        return bool(np.max(errors, initial=0.0) <= TASK_TOL)

    def step(self, clock: Callable[[], float] | None = None) -> int:
        """One frame of IK, in IK mode with at least one pin or orientation task. With
        ``clock`` (the caller's, [s]): damped least-squares steps until a step moves no q
        entry by more than STEP_TOL (converged, or settled at the closest reachable point) or
        :attr:`budget_s` has passed on ``clock`` (at most MAX_FRAME_STEPS); a pose that has
        converged for unchanged tasks is not stepped again. Without ``clock``:
        ``steps_per_frame`` steps. Returns the number of steps run."""
        self.last_steps = 0
        if self.mode is not Mode.IK or not (self.pins or self.orients):
            self.converged = True
            return 0
        tasks = self.tasks()
        q = self.q
        if clock is None:
            for _ in range(self.steps_per_frame):
                q = armik.ik_step(self.model, tasks, q, damping=self.damping)
            self.q = np.asarray(q, dtype=np.float64)
            self.last_steps = self.steps_per_frame
            return self.steps_per_frame
        key = self._task_key()
        if self._settled is not None and self._settled == key:
            self.converged = True
            return 0
        t0 = clock()
        n = 0
        self.converged = False
        if key != self._last_key:  # the user moved something: relax again
            self._relaxing = self.posture_weight > 0.0 and not self.model.uniform_stiffness
            self._relax_left = RELAX_STEPS
            if self._reference is None:
                self._reference = q.copy()
            self._far = True
        dragged = self.drag is not None and self.drag.q_start is not None
        ref = self.drag.q_start if dragged else self._reference  # type: ignore[union-attr]
        ref = q if ref is None else ref
        pull = self.posture_weight * self._relax_weights()
        wraps = self.model.limits.wraps
        while n < MAX_FRAME_STEPS:
            q_in = q
            if self._relaxing:
                # first a small pull toward the pose the drag began at, stiff joints most,
                # so a long drag does not wander into a bow; once that balance has settled
                # the target tasks alone converge exactly
                d = ref - q
                d[wraps] = np.mod(d[wraps] + math.pi, 2.0 * math.pi) - math.pi
                q_in = q + pull * d
            step_tasks = tasks
            if self._far:
                step_tasks, self._far = self._reach_tasks(q_in)
            qn = np.asarray(armik.ik_step(self.model, step_tasks, q_in, damping=self.damping))
            n += 1
            moved = float(np.max(np.abs(qn - q))) if len(qn) else 0.0
            q = qn
            if self._relaxing:
                self._relax_left -= 1
                if moved <= RELAX_TOL or self._relax_left <= 0:
                    self._relaxing = False
            elif moved <= STEP_TOL or (moved <= NEAR_STEP and self._tasks_met(q)):
                self.converged = True
                self._reference = None
                break
            if clock() - t0 >= self.budget_s:
                break
        self.q = q
        self.last_steps = n
        self._last_key = self._task_key()
        self._settled = self._last_key if self.converged else None
        return n

"""The kinematic tree: an immutable model built from a :class:`ModelSpec`.

Links are ordered root first, then the child of each joint in joint order; joints are ordered
depth-first from the root, siblings in file order (so a file written depth-first keeps its
order). q holds one entry per revolute/prismatic joint, three per ball joint (rotation vector,
axis * angle [rad], in the joint frame), six per free joint (translation [m] in the joint frame,
then a rotation vector [rad]; only from the root link) and none for fixed joints, in joint
order. q names: the joint's name for one entry, ``name.x/.y/.z`` for a ball and
``name.x/.y/.z/.rx/.ry/.rz`` for a free joint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from armik.core import checks, codegen
from armik.core import kernel as K
from armik.core.checks import vec3
from armik.core.limits import TWO_PI, JointLimits, wrap_angle
from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec, entry_names
from armik.core.transforms import rpy_to_matrix
from armik.core.validate import check_spec
from armik.errors import ConfigError, IKError, UnknownNameError

F64 = NDArray[np.float64]

_KIND_CODE = {
    JointKind.FIXED: K.K_FIXED,
    JointKind.REVOLUTE: K.K_REVOLUTE,
    JointKind.PRISMATIC: K.K_PRISMATIC,
    JointKind.BALL: K.K_BALL,
    JointKind.FREE: K.K_FREE,
}


def _order(spec: ModelSpec, root: str) -> tuple[tuple[JointSpec, ...], tuple[LinkSpec, ...]]:
    by_parent: dict[str, list[JointSpec]] = {}
    for j in spec.joints:
        by_parent.setdefault(j.parent, []).append(j)
    link_by_name = {lk.name: lk for lk in spec.links}
    joints: list[JointSpec] = []
    stack = list(reversed(by_parent.get(root, [])))
    while stack:
        j = stack.pop()
        joints.append(j)
        stack.extend(reversed(by_parent.get(j.child, [])))
    links = (link_by_name[root], *(link_by_name[j.child] for j in joints))
    return tuple(joints), links


def _record(j: JointSpec, parent: int, child: int, qi: int) -> K.JointRec:
    tx, ty, tz = (float(v) for v in j.origin_xyz)
    O: K.R9 | None = None
    if any(abs(a) > 0.0 for a in j.origin_rpy):
        O = tuple(float(v) for v in rpy_to_matrix(j.origin_rpy).ravel())  # type: ignore[assignment]
    n = math.sqrt(sum(float(a) * float(a) for a in j.axis))
    ax, ay, az = (float(a) / n for a in j.axis) if n > 0.0 else (0.0, 0.0, 1.0)
    axc = -1
    for k, v in enumerate((ax, ay, az)):
        if abs(abs(v) - 1.0) < 1e-15 and all(abs(w) == 0.0 for i, w in enumerate((ax, ay, az))
                                             if i != k):
            axc = k
            ax, ay, az = [math.copysign(1.0, v) if i == k else 0.0 for i in range(3)]
    return (_KIND_CODE[j.kind], parent, child, qi, tx, ty, tz, O, axc, ax, ay, az)


def _check_rest_finite(spec: ModelSpec, joints: Sequence[JointSpec],
                       recs: Sequence[K.JointRec], n_links: int, q_rest: list[float]) -> None:
    """Every link's world transform at the rest pose is finite; otherwise ConfigError naming
    the first joint whose child frame overflows (e.g. origins of 1e308 adding up to inf)."""
    Rs: list[K.R9] = [K.IDENTITY9] * n_links
    ps: list[K.P3] = [K.ZERO3] * n_links
    for j, rec in zip(joints, recs):
        K.forward((rec,), q_rest, Rs, ps)
        child = rec[2]
        if not all(map(math.isfinite, (*Rs[child], *ps[child]))):
            raise ConfigError(
                f"the link frame '{j.child}' is not finite at the rest pose (overflow)",
                path=spec.source, field=f"joint '{j.name}'.origin",
                hint="use origins of a sane size [m] (the sum along the chain must stay finite)")


def _wraps(j: JointSpec) -> bool:
    return j.kind is JointKind.REVOLUTE and (
        j.wraps or (j.upper[0] - j.lower[0]) >= TWO_PI - 1e-9
    )


class Model:
    """An immutable kinematic tree. Build with ``Model(spec)`` (validates, no I/O)."""

    def __init__(self, spec: ModelSpec) -> None:
        root = check_spec(spec)
        joints, links = _order(spec, root)
        self.spec = spec
        self.name = spec.name
        self.source = spec.source
        self.joints: tuple[JointSpec, ...] = joints
        self.links: tuple[LinkSpec, ...] = links
        self.link_names: tuple[str, ...] = tuple(lk.name for lk in links)
        self._link_index = {n: i for i, n in enumerate(self.link_names)}
        self._joint_by_name = {j.name: j for j in joints}
        recs: list[K.JointRec] = []
        slices: dict[str, slice] = {}
        lower: list[float] = []
        upper: list[float] = []
        vel: list[float] = []
        wraps: list[bool] = []
        stiff: list[float] = []
        q_names: list[str] = []
        qi = 0
        parent_joint_of_link = [-1] * len(links)
        for ji, j in enumerate(joints):
            child = self._link_index[j.child]
            parent_joint_of_link[child] = ji
            recs.append(_record(j, self._link_index[j.parent], child, qi))
            n = j.kind.nq
            slices[j.name] = slice(qi, qi + n)
            w = _wraps(j)
            for k in range(n):
                lo, hi = float(j.lower[k]), float(j.upper[k])
                if w and not (math.isfinite(lo) and math.isfinite(hi)):
                    lo, hi = -math.pi, math.pi
                lower.append(lo)
                upper.append(hi)
                vel.append(math.inf if j.velocity is None else float(j.velocity))
                wraps.append(w)
                stiff.append(float(j.stiffness))
            q_names.extend(entry_names(j.name, j.kind))
            qi += n
        self.dof: int = qi
        # the q entries of free joints (a floating root's translation and rotation vector)
        self.floating: tuple[int, ...] = tuple(
            k for j in joints if j.kind is JointKind.FREE for k in range(
                slices[j.name].start, slices[j.name].stop))
        self.joint_names: tuple[str, ...] = tuple(j.name for j in joints if j.kind.nq > 0)
        self.q_names: tuple[str, ...] = tuple(q_names)
        self._slices = slices
        self._recs: tuple[K.JointRec, ...] = tuple(recs)
        self.limits = JointLimits(
            np.array(lower, dtype=np.float64),
            np.array(upper, dtype=np.float64),
            np.array(vel, dtype=np.float64),
            np.array(wraps, dtype=np.bool_),
        )
        _check_rest_finite(spec, joints, recs, len(links), self.rest_pose().tolist())
        stiffness = np.array(stiff, dtype=np.float64)
        stiffness.setflags(write=False)
        self.stiffness: F64 = stiffness  # per q entry, the IK's damping weight W_q
        self.uniform_stiffness = bool(np.all(stiffness == 1.0))
        self._lower_list = tuple(lower)
        self._upper_list = tuple(upper)
        self._wraps_list = tuple(wraps)
        self._velocity_list = tuple(vel)
        # per link: the joint records from the root down to it, and the movable ones
        anc: list[tuple[K.JointRec, ...]] = []
        for li in range(len(links)):
            chain: list[K.JointRec] = []
            ji = parent_joint_of_link[li]
            while ji >= 0:
                chain.append(recs[ji])
                ji = parent_joint_of_link[recs[ji][1]]
            anc.append(tuple(reversed(chain)))
        self._anc = tuple(anc)
        self._anc_movable = tuple(tuple(r for r in a if r[0] != K.K_FIXED) for a in anc)
        cols: list[tuple[int, ...]] = []
        for a in self._anc_movable:
            c: list[int] = []
            for r in a:
                c.extend(range(r[3], r[3] + K.NQ[r[0]]))
            cols.append(tuple(c))
        self._cols = tuple(cols)
        self._wrap_base = tuple(0.5 * (a + b) - math.pi for a, b in zip(lower, upper))
        # straight-line FK of the whole tree, compiled once (source kept: _fk_all.source)
        self._fk_all = codegen.compile_fk(
            self._recs, {self._link_index[j.child]: j.name for j in joints})
        self._parent_link = tuple(
            None if pj < 0 else self.link_names[recs[pj][1]] for pj in parent_joint_of_link
        )

        self._frozen = True

    def __setattr__(self, name: str, value: object) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(f"Model is immutable: cannot set '{name}'; build a new Model")
        object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ names and structure

    def __repr__(self) -> str:
        return f"Model({self.name!r}, links={len(self.links)}, dof={self.dof})"

    def link_index(self, link: str) -> int:
        """Index of ``link`` in :attr:`link_names`; UnknownNameError (with suggestions) if none."""
        try:
            return self._link_index[link]
        except KeyError:
            raise UnknownNameError("link", link, self.link_names,
                                   context=f"model '{self.name}'") from None

    def joint(self, name: str) -> JointSpec:
        """The :class:`JointSpec` called ``name`` (fixed joints included)."""
        try:
            return self._joint_by_name[name]
        except KeyError:
            raise UnknownNameError("joint", name, [j.name for j in self.joints],
                                   context=f"model '{self.name}'") from None

    def parent_link(self, link: str) -> str | None:
        """Name of the parent of ``link``, None for the root."""
        return self._parent_link[self.link_index(link)]

    def joint_slice(self, joint: str) -> slice:
        """Where ``joint``'s entries live in q (empty for a fixed joint)."""
        self.joint(joint)
        return self._slices[joint]

    def moving_entries(self, link: str) -> tuple[int, ...]:
        """The q entries that move ``link``: those of the movable joints from the root down."""
        return self._cols[self.link_index(link)]

    def rest_pose(self) -> F64:
        """The pose ``q = 0`` moved into the limits (a fresh array)."""
        return np.clip(np.zeros(self.dof), self.limits.lower, self.limits.upper)

    def project_list(self, q: list[float]) -> list[float]:
        """``limits.project`` on a list of floats (no numpy calls): wrap or clip into limits."""
        out = q
        for i, v, lo_i, hi_i, wr, base in zip(range(len(q)), q, self._lower_list,
                                               self._upper_list, self._wraps_list,
                                               self._wrap_base):
            if wr:
                if v < base or v >= base + TWO_PI:
                    out = out if out is not q else q[:]
                    out[i] = wrap_angle(v, base)
            elif v < lo_i or v > hi_i:
                out = out if out is not q else q[:]
                out[i] = lo_i if v < lo_i else hi_i
        return out

    def subset_records(self, link_ids: Sequence[int]) -> tuple[K.JointRec, ...]:
        """Joint records needed to place the given links, parents first."""
        need: set[int] = set()
        for li in link_ids:
            need.update(r[2] for r in self._anc[li])
        return tuple(r for r in self._recs if r[2] in need)

    # ------------------------------------------------------------------ kinematics

    def _q_list(self, q: Sequence[float] | F64) -> list[float]:
        """The joint vector ``q`` as a list of floats: shape (dof,), every entry finite and within
        :data:`~armik.core.checks.MAX_Q`, else IKError."""
        return checks.q_bounded(checks.q_vector(q, self.dof, self.q_names, self.name),
                                self.q_names)

    def _finite_out(self, values: F64, q: list[float]) -> F64:
        """``values`` if every entry is finite, else IKError (a q so large that a link's
        frame overflows, e.g. a prismatic joint with unbounded limits at 1e308 [m])."""
        if not np.isfinite(values).all():
            raise IKError(f"q puts a link at a non-finite place (overflow) for model "
                          f"'{self.name}'; keep q within a sane range (largest |q| "
                          f"{max(map(abs, q), default=0.0):.3g})")
        return values

    def _raw(self, q: list[float]) -> tuple[list[K.R9], list[K.P3]]:
        n = len(self.links)
        Rs: list[K.R9] = [K.IDENTITY9] * n
        ps: list[K.P3] = [K.ZERO3] * n
        self._fk_all.fn(q, Rs, ps)
        return Rs, ps

    def forward_array(self, q: Sequence[float] | F64) -> F64:
        """World transforms of every link, (n_links, 4, 4), in :attr:`link_names` order.
        IKError for a q that is not ``dof`` finite numbers or whose transforms overflow."""
        qv = self._q_list(q)
        Rs, ps = self._raw(qv)
        n = len(Rs)
        T = np.zeros((n, 4, 4))
        T[:, :3, :3] = np.array(Rs).reshape(n, 3, 3)
        T[:, :3, 3] = ps
        T[:, 3, 3] = 1.0
        return self._finite_out(T, qv)

    def forward(self, q: Sequence[float] | F64) -> dict[str, F64]:
        """World transform (4x4) of every link, by link name."""
        T = self.forward_array(q)
        return {name: T[i] for i, name in enumerate(self.link_names)}

    def point_position(self, q: Sequence[float] | F64, link: str,
                       point: Sequence[float] = (0.0, 0.0, 0.0)) -> F64:
        """World position [m] of ``point`` (in ``link``'s frame [m])."""
        li = self.link_index(link)
        n = len(self.links)
        qv = self._q_list(q)
        Rs: list[K.R9] = [K.IDENTITY9] * n
        ps: list[K.P3] = [K.ZERO3] * n
        K.forward(self._anc[li], qv, Rs, ps)
        x, y, z = vec3(point, "point")
        return self._finite_out(np.array(K.point_world(Rs[li], ps[li], (x, y, z))), qv)

    def point_jacobian(self, q: Sequence[float] | F64, link: str,
                       point: Sequence[float] = (0.0, 0.0, 0.0)) -> F64:
        """The 3 x dof world-frame Jacobian of ``point`` (in ``link``'s frame [m]): column k is
        the point's world velocity [m/s] per unit rate of q[k]."""
        li = self.link_index(link)
        n = len(self.links)
        qv = self._q_list(q)
        Rs: list[K.R9] = [K.IDENTITY9] * n
        ps: list[K.P3] = [K.ZERO3] * n
        K.forward(self._anc[li], qv, Rs, ps)
        x, y, z = vec3(point, "point")
        pw = K.point_world(Rs[li], ps[li], (x, y, z))
        cols = K.point_columns(self._anc_movable[li], qv, Rs, ps, pw)
        J = np.zeros((3, self.dof))
        if cols:
            J[:, list(self._cols[li])] = np.array(cols).T
        return self._finite_out(J, qv)

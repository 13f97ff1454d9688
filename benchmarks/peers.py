"""The peers of benchmarks/bench_ik.py, built from armik's own models so every figure uses the
same chain, targets and start pose: roboticstoolbox's C++ ``ik_LM`` (an ETS per chain) and
pinocchio's stacked-Jacobian damped least-squares step (a pinocchio model per tree).

Neither is a dependency of armik: install them in a scratch venv
(``pip install roboticstoolbox-python pin``) and run the benchmark there with this checkout on
``PYTHONPATH``. :func:`available` says which ones import; each builder checks its forward
kinematics against armik's before a figure is taken (to 1e-9 m / 1e-9).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

import armik
from armik.core.spec import JointKind
from armik.core.transforms import exp_so3, rpy_to_matrix


def available() -> dict[str, str]:
    """``{"rtb": version, "pin": version}`` for the peers that import."""
    out = {}
    for key, mod in (("rtb", "roboticstoolbox"), ("pin", "pinocchio")):
        try:
            out[key] = importlib.import_module(mod).__version__
        except Exception:  # any failure to import means: not available
            continue
    return out


def _chain(model: armik.Model, link: str) -> list[Any]:
    """The joints from the root down to ``link``."""
    out = []
    lk: str | None = link
    while lk is not None and model.parent_link(lk) is not None:
        j = next(j for j in model.joints if j.child == lk)
        out.append(j)
        lk = j.parent
    return out[::-1]


def ets_for(model: armik.Model, link: str) -> Any:
    """roboticstoolbox ETS from the root to ``link`` (revolute/prismatic joints on +-x, y, z,
    fixed joints; URDF origins), with the joint limits."""
    import roboticstoolbox as rtb

    ets = rtb.ETS()
    for j in _chain(model, link):
        for k, v in enumerate(j.origin_xyz):
            if v != 0.0:
                ets *= (rtb.ET.tx, rtb.ET.ty, rtb.ET.tz)[k](float(v))
        r, p, y = (float(a) for a in j.origin_rpy)
        for f, v in ((rtb.ET.Rz, y), (rtb.ET.Ry, p), (rtb.ET.Rx, r)):
            if v != 0.0:
                ets *= f(v)
        if j.kind is JointKind.FIXED:
            continue
        ax = np.asarray(j.axis, dtype=float)
        ax = ax / np.linalg.norm(ax)
        k = int(np.argmax(np.abs(ax)))
        if abs(abs(ax[k]) - 1.0) > 1e-12 or j.kind not in (JointKind.REVOLUTE,
                                                           JointKind.PRISMATIC):
            raise ValueError(f"joint {j.name}: only axis-aligned revolute/prismatic joints")
        make = ((rtb.ET.Rx, rtb.ET.Ry, rtb.ET.Rz) if j.kind is JointKind.REVOLUTE
                else (rtb.ET.tx, rtb.ET.ty, rtb.ET.tz))[k]
        ets *= make(qlim=[float(j.lower[0]), float(j.upper[0])], flip=bool(ax[k] < 0))
    cols = list(model.moving_entries(link))
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(model.limits.lower, model.limits.upper)
        if not np.allclose(ets.eval(q[cols]), model.forward(q)[link], atol=1e-9):
            raise AssertionError(f"rtb ETS of {model.name}/{link} disagrees with armik's FK")
    return ets


def ik_lm(ets: Any, T: np.ndarray, q0: np.ndarray, full: bool) -> np.ndarray | None:
    """roboticstoolbox's C++ ik_LM (Chan damping, its default): q or None when it reports no
    success. Tolerance as tight as it goes (its E is 0.5 e^T e); 30 iterations a search, 100
    searches, joint limits on."""
    mask = [1.0] * 6 if full else [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    sol = ets.ik_LM(T, q0=q0, ilimit=30, slimit=100, tol=1e-14, mask=mask, joint_limits=True)
    return np.asarray(sol.q) if sol.success else None


class PinStep:
    """pinocchio's stacked-Jacobian damped least-squares step for point pins on link origins:
    FK, frame placements, joint Jacobians, one ``(J J^T + lam I)^-1`` solve with
    ``lam = damping + |e|^2`` (armik's error-scaled damping), integrate, clip to limits."""

    def __init__(self, model: armik.Model, links: Sequence[str]) -> None:
        import pinocchio as pin

        self.pin = pin
        pm = pin.Model()
        frame_of: dict[str, tuple[int, Any]] = {model.link_names[0]: (0, pin.SE3.Identity())}
        self.q_index: list[tuple[JointKind, int, int, int]] = []  # kind, armik qi, pin iq, nq
        for j in model.joints:
            pj, M = frame_of[j.parent]
            M = M * pin.SE3(rpy_to_matrix(j.origin_rpy), np.asarray(j.origin_xyz, float))
            ax = np.asarray(j.axis, dtype=float)
            ax = ax / np.linalg.norm(ax)
            if j.kind is JointKind.FIXED:
                frame_of[j.child] = (pj, M)
                continue
            if j.kind is JointKind.REVOLUTE:
                jm = pin.JointModelRevoluteUnaligned(ax)
            elif j.kind is JointKind.PRISMATIC:
                jm = pin.JointModelPrismaticUnaligned(ax)
            elif j.kind is JointKind.BALL:
                jm = pin.JointModelSpherical()
            elif j.kind is JointKind.FREE:  # translation in the joint frame, then the turn
                jm = pin.JointModelFreeFlyer()
            else:
                raise ValueError(f"joint kind {j.kind} has no pinocchio counterpart here")
            jid = pm.addJoint(pj, jm, M, j.name)
            frame_of[j.child] = (jid, pin.SE3.Identity())
            s = model.joint_slice(j.name)
            self.q_index.append((j.kind, s.start, pm.joints[jid].idx_q, s.stop - s.start))
        self.fids = []
        for lk in links:
            pj, M = frame_of[lk]
            self.fids.append(pm.addFrame(pin.Frame(lk, pj, 0, M, pin.FrameType.OP_FRAME)))
        self.pm = pm
        self.pd = pm.createData()
        lo, hi = np.full(pm.nq, -np.inf), np.full(pm.nq, np.inf)
        for kind, qi, iq, _n in self.q_index:
            if kind not in (JointKind.BALL, JointKind.FREE):
                lo[iq], hi[iq] = model.limits.lower[qi], model.limits.upper[qi]
        self.lo, self.hi = lo, hi
        self.links = list(links)
        rng = np.random.default_rng(1)
        q = rng.uniform(*model.limits.sampling_bounds())
        pin.framesForwardKinematics(pm, self.pd, self.q(q))
        poses = model.forward(q)
        for lk, fid in zip(links, self.fids):
            if not np.allclose(self.pd.oMf[fid].homogeneous, poses[lk], atol=1e-9):
                raise AssertionError(f"pinocchio model of {model.name} disagrees at {lk}")

    def q(self, q_armik: np.ndarray) -> np.ndarray:
        """pinocchio's q (unit quaternions x, y, z, w for ball joints; translation then that
        quaternion for a free joint) of armik's q."""
        out = np.zeros(self.pm.nq)
        for kind, qi, iq, n in self.q_index:
            if kind is JointKind.BALL:
                R = exp_so3(q_armik[qi:qi + 3])
                out[iq:iq + 4] = self.pin.Quaternion(R).coeffs()
            elif kind is JointKind.FREE:  # (x, y, z, qx, qy, qz, qw)
                out[iq:iq + 3] = q_armik[qi:qi + 3]
                out[iq + 3:iq + 7] = self.pin.Quaternion(exp_so3(q_armik[qi + 3:qi + 6])).coeffs()
            else:
                out[iq:iq + n] = q_armik[qi:qi + n]
        return out

    def step(self, q: np.ndarray, targets: Sequence[np.ndarray], damping: float) -> np.ndarray:
        """One step from pinocchio's ``q`` towards the targets [m] of the link origins."""
        pin, pm, pd = self.pin, self.pm, self.pd
        pin.forwardKinematics(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, q)
        J = np.vstack([pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                       for fid in self.fids])
        e = np.concatenate([t - pd.oMf[fid].translation for t, fid in zip(targets, self.fids)])
        m = J.shape[0]
        dq = J.T @ np.linalg.solve(J @ J.T + (damping + float(e @ e)) * np.eye(m), e)
        return np.clip(pin.integrate(pm, q, dq), self.lo, self.hi)


def finite(x: float) -> str:
    """``x`` with 3 decimals, or n/a."""
    return "n/a" if not math.isfinite(x) else f"{x:.3f}"

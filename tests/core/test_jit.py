"""The compiled path (armik.core.jit, armik.core.jitkernel: numba) computes what
armik.core.reference defines, to 1e-12, on hypothesis-generated trees and task mixes; its solves
end as the float path's do (success, limits, the closest reachable point); and it is loaded only
when a process has used IK long enough, never at ``import armik``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import armik
from armik.core import jit
from armik.core.so3 import exp_so3, log_so3
from armik.core.solver import Solver
from armik.core.spec import JointKind
from armik.core.taskproblem import TaskProblem
from armik.errors import IKError, UnknownNameError
from tests.core.test_api_refuses import _chain
from tests.core.test_fast_tasks_vs_reference import draw_q, draw_tasks, stiffened
from tests.helpers.strategies import models

ROOT = Path(__file__).resolve().parents[2]

# the first test here compiles the kernels when numba's cache lacks them (a fresh checkout,
# an edit of armik/core/jitkernel.py): ~30 s of CPU, minutes on a loaded host
pytestmark = pytest.mark.timeout(1200)


@settings(max_examples=150, deadline=None)
@given(models(max_links=9), st.data())
def test_compiled_errors_jacobian_and_step_equal_the_reference(kn, model, data):
    seed = data.draw(st.integers(0, 2**31))
    if data.draw(st.booleans()):  # joint stiffness: the columns are scaled
        model = stiffened(model, data)
    rng = np.random.default_rng(seed)
    tasks = draw_tasks(model, data, rng, 4)
    q = draw_q(model, data, rng)
    call = jit.bind(Solver(model), tasks)
    assert call is not None
    slow = TaskProblem(model, tasks)
    sev = slow.evaluate(q.tolist())
    b = call.b
    nl = len(model.links)
    R, p = np.empty((nl, 3, 3)), np.empty((nl, 3))
    e, err2 = np.empty(b.dims[5]), np.empty(b.nt)
    marr, targ, cols, rows = kn.views(*call.args)
    assert rows == len(sev.e)
    E, E_t, worst = kn.evaluate(*marr, *targ, q, R, p, e, err2)
    np.testing.assert_allclose(e, sev.e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(E, sev.E, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(E_t, sev.E_targets, rtol=1e-12, atol=1e-15)
    hard = [x for x, h in zip(err2, b.hard) if h]
    np.testing.assert_allclose(hard, sev.err2, rtol=1e-12, atol=1e-15)
    assert worst == max(hard, default=0.0)
    J = np.empty((rows, b.nc))
    kn.jacobian(*marr[:3], marr[4], marr[5], *targ[:3], targ[4], *targ[5:8], targ[9], cols[0],
                q, R, p, e, J)
    j_ref = slow.columns(sev)
    np.testing.assert_allclose(J, j_ref[:, b.qcols], rtol=0, atol=1e-12)
    assert not np.delete(j_ref, b.qcols, axis=1).any()  # the left-out columns are zero
    max_step = float(rng.choice([0.05, 0.2, 1.2]))
    if data.draw(st.booleans()):
        call.set_speed_caps(0.01)
        slow.set_speed_caps(0.01)
        cols = kn.views(*call.args)[2]
    lam = 1e-3 + sev.E
    got = np.empty(model.dof)
    kn.step(J, e, q, lam, max_step, cols[7], cols[6], *cols[1:6], got)
    want = np.array(slow.step(sev, j_ref, lam, max_step))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert model.limits.contains(got)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(models(max_links=8), st.data())
def test_compiled_ik_step_equals_the_float_path(compiled, model, data):
    """The public ik_step (damping, lm_damping, max_step, dt) on both paths, to 1e-12."""
    seed = data.draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    tasks = draw_tasks(model, data, rng, 3)
    q = draw_q(model, data, rng, at_limits=False)
    # damping as the viewer's drags use it (1e-3); far smaller damping makes ill-conditioned
    # solves whose two float orders differ by more than 1e-12
    kw = {"damping": float(rng.choice([1e-3, 1e-2])), "lm_damping": float(rng.choice([0.0, 1.0])),
          "max_step": float(rng.choice([0.05, 1.2])),
          "dt": None if rng.random() < 0.5 else 0.01}
    got = armik.ik_step(model, tasks, q, **kw)
    old = jit.set_mode("0")
    try:
        want = armik.ik_step(model, tasks, q, **kw)
    finally:
        jit.set_mode(old)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


CHAINS = [("planar3", "tip"), ("planar10", "tip"), ("desk_arm", "end_effector_link"),
          ("benchmarks/urdf/ur5.urdf", "tool0"), ("benchmarks/urdf/panda.urdf", "tool0")]


def _both(monkeypatch, model, tasks, **kw):
    monkeypatch.setattr(jit._LOADER, "mode", "1")
    a = armik.solve_ik(model, tasks, model.rest_pose(), **kw)
    monkeypatch.setattr(jit._LOADER, "mode", "0")
    b = armik.solve_ik(model, tasks, model.rest_pose(), **kw)
    return a, b


@pytest.mark.parametrize(("source", "link"), CHAINS)
def test_compiled_solves_end_as_the_float_path(compiled, monkeypatch, source, link):
    """Random reachable targets (pins, full poses, a pin with an aim): the same success, q
    within limits, the same iterations and restarts, q equal to 1e-9 (both paths reach the
    same point of the same attempt)."""
    m = armik.load_model(source if "/" not in source else str(ROOT / source))
    rng = np.random.default_rng(7)
    same = total = 0
    for i in range(12):
        T = m.forward(rng.uniform(m.limits.lower, m.limits.upper))[link]
        mix = i % 3
        tasks = ([armik.Pin(link, (0, 0, 0), T[:3, 3])] if mix == 0 else
                 list(armik.full_pose(link, T)) if mix == 1 else
                 [armik.Pin(link, (0, 0, 0), T[:3, 3]), armik.Aim(link, (0, 0, 1), T[:3, 2])])
        a, b = _both(monkeypatch, m, tasks)
        assert a.converged == b.converged and a.converged
        assert m.limits.contains(a.q) and a.error <= 1e-6
        assert len(a.errors) == len(b.errors)
        total += 1
        same += (a.iterations == b.iterations and a.restarts == b.restarts
                 and float(np.abs(a.q - b.q).max()) < 1e-9)
    assert same == total


def test_compiled_solve_of_an_unreachable_pin_stops_where_the_float_path_does(compiled,
                                                                             monkeypatch):
    m = armik.load_model("planar3")
    far = [armik.Pin("tip", (0, 0, 0), (5.0, 1.0, 0.0))]
    a, b = _both(monkeypatch, m, far)
    assert not a.converged and not b.converged
    assert a.error == pytest.approx(b.error, rel=1e-9)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    assert m.limits.contains(a.q)
    reach = np.linalg.norm(m.forward(a.q)["tip"][:3, 3])
    assert a.error == pytest.approx(np.linalg.norm([5.0, 1.0, 0.0]) - reach, rel=1e-6)


def test_compiled_posture_and_floating_root_crouch(compiled, monkeypatch):
    """The humanoid's crouch (feet pinned, the pelvis 0.15 m lower, a posture): both paths
    within 1 mm, within limits; the posture shapes both alike."""
    m = armik.load_model("humanoid")
    rest = m.forward(m.rest_pose())
    tasks = [armik.Pin(f, (0, 0, 0), rest[f][:3, 3]) for f in ("foot_l", "foot_r")]
    tasks += [armik.Pin("pelvis", (0, 0, 0), rest["pelvis"][:3, 3] + [0.0, 0.0, -0.15]),
              armik.Posture(m.rest_pose(), 1e-2)]
    a, b = _both(monkeypatch, m, tasks)
    assert a.converged and b.converged and max(a.errors) <= 1e-6
    assert len(a.errors) == 3 and m.limits.contains(a.q)
    np.testing.assert_allclose(a.q, b.q, atol=1e-6)
    got = m.forward(a.q)
    assert np.linalg.norm(got["pelvis"][:3, 3] - tasks[2].target) <= 1e-6
    only = armik.solve_ik(m, [armik.Posture(m.rest_pose(), 1.0)], m.rest_pose())
    assert only.converged and only.errors == () and only.iterations >= 1


def test_compiled_path_refuses_overflow_as_the_float_path_does(compiled):
    m = armik.Model(_chain(1e308))  # finite frames, but any error against it overflows
    for call in (lambda: armik.solve_ik(m, [armik.Pin("l1", (0, 0, 0), (0, 0, 0))]),
                 lambda: armik.ik_step(m, [armik.Pin("l1", (0, 0, 0), (0, 0, 0))], [])):
        with pytest.raises(IKError, match=r"the pin errors overflow"):
            call()
    fine = armik.solve_ik(armik.Model(_chain(0.5)), [armik.Pin("l1", (0, 0, 0), (0, 1, 0))])
    assert not fine.converged and fine.error == pytest.approx(math.hypot(0.5, 1.0))


def test_the_solver_keeps_the_compiled_arrays_and_the_model_none(compiled):
    m = armik.load_model("planar10")
    before = set(vars(m))
    solver = Solver(m)
    pins = [armik.Pin("tip", (0, 0, 0), (0.3, 0.4, 0.0))]
    a = armik.solve_ik(solver, pins)
    armik.ik_step(solver, [*pins, armik.Orient("tip", (0.0, 0.0, 0.3))], a.q)
    assert None in solver.compiled and len(solver.compiled) == 3  # the model, two mixes
    assert not solver.structures and not solver.plans
    assert set(vars(m)) == before


def test_task_types_of_the_callers_and_bad_links_take_the_float_path(compiled):
    m = armik.load_model("planar3")

    class Half(armik.Pin):
        pass

    assert jit.bind(Solver(m), [Half("tip", (0, 0, 0), (0.2, 0.1, 0.0))]) is None
    assert jit.bind(Solver(m), (t for t in [armik.Pin("tip")])) is None  # not a list
    with pytest.raises(UnknownNameError, match="tipp"):
        armik.solve_ik(m, [armik.Pin("tipp", (0, 0, 0), (0.2, 0.1, 0.0))])
    with pytest.raises(IKError, match="Posture reference has 2 entries"):
        armik.ik_step(m, [armik.Posture([0.0, 0.0])], m.rest_pose())


def test_full_pose_on_the_compiled_path_reaches_1e6(compiled):
    m = armik.load_model(str(ROOT / "benchmarks/urdf/panda.urdf"))
    rng = np.random.default_rng(3)
    for _ in range(5):
        T = m.forward(rng.uniform(m.limits.lower, m.limits.upper))["tool0"]
        res = armik.solve_ik(m, list(armik.full_pose("tool0", T)))
        got = m.forward(res.q)["tool0"]
        assert res.converged and m.limits.contains(res.q)
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) <= 1e-6
        assert np.linalg.norm(log_so3(T[:3, :3] @ got[:3, :3].T)) <= 1e-6


# ---------------------------------------------------------------------------- when it loads

def test_auto_waits_for_the_time_spent_and_a_recorded_compile(kn, tmp_path):
    marker = tmp_path / "jit.ready"
    loader = jit.Loader("auto", after_s=0.5, marker=marker)
    assert loader.get() is None  # nothing spent yet
    jit.write_marker(marker)  # a compile recorded for this source and numba
    assert loader.get() is None
    loader.count(0.6)
    assert loader.get() is not None and loader.kernels is not None
    assert json.loads(marker.read_text())["source"][0][0] == (ROOT / "armik/core/jitkernel.py"
                                                          ).stat().st_size


class _Running:
    """A background compile that has not finished."""

    returncode = None

    def poll(self):
        return None


def test_auto_ignores_a_stale_marker_and_never_compiles_in_the_call(tmp_path, monkeypatch):
    marker = tmp_path / "jit.ready"
    marker.write_text(json.dumps({"source": [0, 0], "numba": "0", "python": "x"}))
    started = []
    monkeypatch.setattr(jit, "_start_compile", lambda m: started.append(m) or _Running())
    loader = jit.Loader("auto", after_s=0.0, marker=marker)
    loader.count(1.0)
    assert loader.get() is None and loader.kernels is None and not loader.failed
    assert started == [marker]  # the compile went to a background process
    other = jit.Loader("auto", after_s=0.0, marker=marker)
    other.count(1.0)
    assert other.get() is None and started == [marker]  # one compile at a time (the lock)
    jit._lock_path(marker).unlink()


def test_without_numba_auto_stays_on_floats(tmp_path, monkeypatch):
    from importlib import metadata

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    monkeypatch.setattr(jit, "_start_compile", lambda m: pytest.fail("a compile was started"))
    loader = jit.Loader("auto", after_s=0.0, marker=tmp_path / "m")
    loader.count(1.0)
    assert loader.get() is None and "numba" in loader.failed
    assert jit.Loader("0").get() is None


def test_the_background_compile_command_writes_its_marker(tmp_path):
    marker = tmp_path / "sub" / "jit.ready"
    env = {k: v for k, v in os.environ.items() if k != "ARMIK_JIT"}
    env["PYTHONPATH"] = str(ROOT)
    done = subprocess.run(jit.compile_command(marker), cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert not jit._lock_path(marker).exists()
    loader = jit.Loader("auto", after_s=0.0, marker=marker)
    loader.count(1.0)
    assert loader.get() is not None


def test_import_and_a_short_session_never_load_numba():
    code = ("import sys, armik\n"
            "m = armik.load_model('planar3')\n"
            "for i in range(20):\n"
            "    armik.solve_ik(m, [armik.Pin('tip', (0, 0, 0), (0.2, 0.1 + 0.01 * i, 0))])\n"
            "print('numba' in sys.modules, 'llvmlite' in sys.modules)\n")
    env = {k: v for k, v in os.environ.items() if k != "ARMIK_JIT"}
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("kind", [JointKind.BALL, JointKind.FREE])
def test_rotation_vectors_longer_than_pi_are_shortened_as_the_reference_does(compiled,
                                                                            monkeypatch, kind):
    """A ball (or free) joint stepped past pi: both paths give the same shorter vector."""
    spec = armik.load_model("planar3").spec
    j0 = spec.joints[0]
    n = kind.nq
    j = replace(j0, kind=kind, lower=(-math.inf,) * n if kind is JointKind.FREE else (-7.0,) * n,
                upper=(math.inf,) * n if kind is JointKind.FREE else (7.0,) * n)
    try:
        m = armik.Model(replace(spec, joints=(j, *spec.joints[1:])))
    except Exception as exc:  # the spec's own checks on the kinds' limit shapes
        pytest.fail(f"model not built: {exc}")
    q = m.rest_pose()
    off = 3 if kind is JointKind.FREE else 0
    q[off:off + 3] = [3.0, 0.5, 0.0]
    poses = m.forward(q)
    tasks = [armik.Orient("tip", poses["tip"][:3, :3] @ exp_so3([0.4, 0, 0]))]
    got = armik.ik_step(m, tasks, q, max_step=1.0)
    monkeypatch.setattr(jit._LOADER, "mode", "0")
    want = armik.ik_step(m, tasks, q, max_step=1.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_compiled_ik_step_moves_q_into_the_limits_and_refuses_bad_q(compiled, monkeypatch):
    """q outside the limits (wrapping and clipped entries), and q that is not finite or
    beyond 1e9: as the float path (Model.project_list, then the checks' messages)."""
    m = armik.load_model("desk_arm")
    tasks = [armik.Pin("end_effector_link", (0, 0, 0), (0.15, 0.05, 0.12))]
    rng = np.random.default_rng(5)
    lo, hi = m.limits.sampling_bounds()
    for _ in range(20):
        q = rng.uniform(lo - 3.0, hi + 3.0)
        got = armik.ik_step(m, tasks, q)
        monkeypatch.setattr(jit._LOADER, "mode", "0")
        want = armik.ik_step(m, tasks, q)
        monkeypatch.setattr(jit._LOADER, "mode", "1")
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        assert m.limits.contains(got)
    with pytest.raises(IKError, match=r"q contains NaN or inf \(at joint1"):
        armik.ik_step(m, tasks, np.full(m.dof, np.nan))
    huge = np.full(m.dof, 2e9)  # beyond the kernel's +-1e9: the float path's projection
    got = armik.ik_step(m, tasks, huge)
    monkeypatch.setattr(jit._LOADER, "mode", "0")
    np.testing.assert_allclose(got, armik.ik_step(m, tasks, huge), rtol=0, atol=1e-12)
    with pytest.raises(IKError, match="entries"):
        armik.ik_step(m, tasks, np.zeros(m.dof + 1))

"""Generated straight-line FK and Jacobian columns equal the generic kernel's loops."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import codegen
from armik.core import kernel as K
from armik.model import builtin_names
from tests.helpers.strategies import models, q_within

BENCH_URDF = Path(__file__).resolve().parents[2] / "benchmarks" / "urdf"
SOURCES = [*builtin_names(), str(BENCH_URDF / "ur5.urdf"), str(BENCH_URDF / "panda.urdf")]


def kernel_fk(model, recs, q):
    n = len(model.links)
    Rs, ps = [K.IDENTITY9] * n, [K.ZERO3] * n
    K.forward(recs, q, Rs, ps)
    return Rs, ps


def generated_fk(model, recs, q):
    n = len(model.links)
    Rs, ps = [K.IDENTITY9] * n, [K.ZERO3] * n
    codegen.compile_fk(recs).fn(q, Rs, ps)
    return Rs, ps


def assert_same_fk(model, recs, q, exact=False):
    Rk, pk = kernel_fk(model, recs, q)
    Rg, pg = generated_fk(model, recs, q)
    if exact:  # the kernel's operations in its order, minus exact no-ops: the same floats
        assert Rg == Rk and pg == pk
    np.testing.assert_allclose(np.array(Rg), np.array(Rk), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(pg), np.array(pk), rtol=0, atol=1e-12)


def assert_same_columns(model, link_ids, q, points, exact=False):
    recs = model.subset_records(sorted(set(link_ids)))
    Rs, ps = kernel_fk(model, recs, q)
    pws = [K.point_world(Rs[li], ps[li], pt) for li, pt in zip(link_ids, points)]
    chains = [model._anc_movable[li] for li in link_ids]
    cache: dict[int, K.R9] = {}
    want = [K.point_columns(ch, q, Rs, ps, pw, cache) for ch, pw in zip(chains, pws)]
    got, norms = codegen.compile_columns(chains).fn(q, Rs, ps, pws)
    assert norms == []
    assert [len(c) for c in got] == [len(c) for c in want]
    if exact:
        assert got == want
    for g, w in zip(got, want):
        if w:
            np.testing.assert_allclose(np.array(g), np.array(w), rtol=0, atol=1e-12)


@pytest.mark.parametrize("source", SOURCES)
def test_generated_fk_and_columns_match_kernel_on_builtin_and_urdf_models(source):
    model = armik.load_model(source)
    rng = np.random.default_rng(3)
    for i in range(24):
        q = rng.uniform(np.maximum(model.limits.lower, -4), np.minimum(model.limits.upper, 4))
        q *= (1.0, 1e-7, 1e-3, 0.0)[i % 4]  # small rotation vectors: the series branches
        assert_same_fk(model, model._recs, q.tolist(), exact=True)
        links = rng.choice(len(model.links), size=min(4, len(model.links)), replace=False)
        points = [tuple(float(v) for v in rng.normal(size=3) * 0.1) for _ in links]
        assert_same_columns(model, [int(li) for li in links], q.tolist(), points, exact=True)


@settings(max_examples=150, deadline=None)
@given(models(max_links=9), st.integers(0, 2**31), st.data())
def test_generated_fk_and_columns_match_kernel_on_random_trees(model, seed, data):
    q = q_within(model, seed).tolist()
    assert_same_fk(model, model._recs, q)
    n = len(model.links)
    links = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=4))
    rng = np.random.default_rng(seed)
    points = [tuple(rng.normal(size=3) * 0.1) for _ in links]
    assert_same_columns(model, links, q, points)


def test_generated_fk_of_a_subset_places_only_those_links():
    model = armik.load_model("humanoid")
    li = model.link_index("hand_l")
    recs = model.subset_records([li])
    q = np.random.default_rng(1).uniform(*model.limits.sampling_bounds()).tolist()
    Rs, ps = generated_fk(model, recs, q)
    placed = {r[2] for r in recs}
    assert li in placed and model.link_index("foot_l") not in placed
    for i in range(len(model.links)):
        if i not in placed and i != 0:
            assert Rs[i] == K.IDENTITY9 and ps[i] == K.ZERO3
    np.testing.assert_allclose(ps[li], model.forward(q)["hand_l"][:3, 3], atol=1e-12)


def test_generated_source_is_kept_and_folds_constants():
    model = armik.load_model("planar3")
    src = codegen.compile_fk(model._recs).source
    assert src.startswith("def fk(q, Rs, ps):")
    # the root is the identity: the first joint's rotation needs no products with it
    first = src.split("# joint", 2)[1]
    assert "* 0.0" not in src and "* 1.0" not in src
    assert "_cos(q[0])" in first


@pytest.mark.parametrize("a,b,want", [
    (2.0, 3.0, 6.0), ("x", 0.0, None), (0.0, "x", None), ("x", 1.0, "x"), ("x", -1.0, "-x"),
    ("x", 2.5, "x * 2.5"), ("x", "y", "x * y"),
])
def test_prod_folds_exact_identities(a, b, want):
    got = codegen._prod(a, b)
    assert (codegen.readable(got) if isinstance(got, str) else got) == want


def test_lin_keeps_kernel_order_and_drops_zeros():
    def lin(terms):
        return codegen.readable(codegen._lin(terms))

    assert lin([(1, "a", 1.0), (1, "b", 0.0), (1, "c", 2.0)]) == "a + c * 2.0"
    assert lin([(1, 1.0, 2.0), (-1, 0.5, 1.0), (1, "x", 1.0)]) == "1.5 + x"
    assert codegen._lin([(-1, "s", "r")]) == "-(s * r)"
    assert codegen._lin([(1, "s", 0.0)]) == 0.0

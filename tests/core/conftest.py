"""Fixtures of the core tests: which IK path solve_ik and ik_step take (armik.core.jit)."""

from __future__ import annotations

import pytest

from armik.core import jit


@pytest.fixture(scope="module")
def kn():
    """The kernels, loaded (or compiled) in this process."""
    loader = jit.Loader("1", marker=None)
    loader.get()
    assert loader.kernels is not None, loader.failed
    return loader.kernels


@pytest.fixture
def compiled(kn, monkeypatch):
    """solve_ik and ik_step on the compiled path."""
    monkeypatch.setattr(jit._LOADER, "kernels", kn)
    monkeypatch.setattr(jit._LOADER, "mode", "1")
    return kn


@pytest.fixture
def floats(monkeypatch):
    """solve_ik and ik_step on the float path."""
    monkeypatch.setattr(jit._LOADER, "mode", "0")

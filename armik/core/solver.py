"""The owner of the code compiled for one model's inverse kinematics.

A :class:`Solver` keeps, for its model, the structure of each set of pinned links
(:class:`armik.core.dls.Structure`: generated FK and Jacobian code, the pin groups) and the plan
of each task mix (:class:`armik.core.fasttasks.Plan`), each built on first use. The model holds
none of it (a :class:`~armik.core.tree.Model` is immutable). :func:`armik.solve_ik` and
:func:`armik.ik_step` take a model or a solver; for a model they use :func:`solver_for`'s one
solver per model (weakly held: dropping the model drops its solver and its code). A session that
keeps its own solver (``Solver(model)``, passed in place of the model) keeps its compiled code for
as long as it lives.
"""

from __future__ import annotations

import weakref
from typing import Any

from armik.core.tree import Model
from armik.errors import IKError


class Solver:
    """The compiled IK code of one model: ``structures`` (pinned links -> Structure),
    ``plans`` ((kind, link) per task -> Plan) and ``compiled`` (the arrays of
    :mod:`armik.core.jit`), filled by the problems built from it."""

    __slots__ = ("__weakref__", "compiled", "model", "plans", "structures")

    def __init__(self, model: Model) -> None:
        if not isinstance(model, Model):
            raise IKError(f"Solver needs a Model, got {type(model).__name__}")
        self.model = model
        self.structures: dict[tuple[int, ...], Any] = {}
        self.plans: dict[tuple[tuple[int, int], ...], Any] = {}
        # the compiled path's arrays (armik.core.jit): None -> the model's, a key -> a mix's
        self.compiled: dict[Any, Any] = {}

    def __repr__(self) -> str:
        return (f"Solver({self.model.name!r}, structures={len(self.structures)}, "
                f"plans={len(self.plans)})")


_SOLVERS: weakref.WeakKeyDictionary[Model, Solver] = weakref.WeakKeyDictionary()


def solver_for(model: Model | Solver) -> Solver:
    """``model`` itself if it is a :class:`Solver`, else the one solver kept for the model;
    IKError for anything else."""
    if type(model) is Solver:
        return model
    if not isinstance(model, Model):
        raise IKError(f"IK needs a Model (armik.load_model) or a Solver, got "
                      f"{type(model).__name__}")
    solver = _SOLVERS.get(model)
    if solver is None:
        solver = _SOLVERS.setdefault(model, Solver(model))
    return solver

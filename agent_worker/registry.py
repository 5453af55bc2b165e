"""Learners by name: the built-in ones, and any a third party registers as a Python entry
point in the group `igrl.learners`, without touching this repository:

    # the third party's pyproject.toml
    [project.entry-points."igrl.learners"]
    mylearner = "mypackage.module:make"

    def make(n, seeds, agent_ids, params, **config) -> Learner   # see agent_worker.learners

`params` is None (start from the learner's own initial parameters) or an array
(n, n_obs, n_actions) to start from; `config` holds the learner's options (JSON values).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points

import numpy as np

from .learners import DEFAULT_ALPHA, DEFAULT_BETA, Learner, Olpomdp, TabularPolicy, UniformRandom
from .qlearning import QLearning
from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

ENTRY_POINT_GROUP = "igrl.learners"
Factory = Callable[..., Learner]


def _zeros(n: int, params) -> np.ndarray:
    return np.zeros((n, N_REDUCED_OBSERVATIONS, N_ACTIONS)) if params is None else params


def _olpomdp(n, seeds, agent_ids, params, alpha: float = DEFAULT_ALPHA, beta: float = DEFAULT_BETA) -> Learner:
    return Olpomdp(_zeros(n, params), seeds, agent_ids, alpha, beta)


def _frozen(n, seeds, agent_ids, params) -> Learner:
    if params is None:
        raise ValueError("the frozen learner needs parameters to start from")
    return TabularPolicy(params, seeds, agent_ids)


def _random(n, seeds, agent_ids, params) -> Learner:
    return UniformRandom(n, seeds, agent_ids)


def _qlearning(n, seeds, agent_ids, params, **config) -> Learner:
    return QLearning(_zeros(n, params), seeds, agent_ids, **config)


BUILTIN: dict[str, Factory] = {
    "olpomdp": _olpomdp,
    "frozen": _frozen,
    "random": _random,
    "qlearning": _qlearning,
}


@dataclass(frozen=True)
class LearnerSpec:
    """A learner by name and options, as a run config, a message or a params file holds it."""

    name: str = "olpomdp"
    config: Mapping = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"name": self.name, "config": dict(self.config)}

    @classmethod
    def from_dict(cls, data) -> LearnerSpec:
        if not isinstance(data, Mapping) or not isinstance(data.get("name"), str):
            raise ValueError(f"a learner is {{'name': str, 'config': {{...}}}}, got {data!r}")
        config = data.get("config", {})
        if not isinstance(config, Mapping) or not all(isinstance(k, str) for k in config):
            raise ValueError(f"a learner's config is a table of named options, got {config!r}")
        return cls(data["name"], dict(config))


def available() -> list[str]:
    """Names of every learner this installation can build."""
    return sorted(set(BUILTIN) | {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)})


def factory(name: str) -> Factory:
    """The factory of a learner name: built in, or found by entry point."""
    if name in BUILTIN:
        return BUILTIN[name]
    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        raise ValueError(f"unknown learner {name!r}; known: {', '.join(available())}")
    try:
        return found[0].load()
    except Exception as error:  # a third party's import error, reported as a usage error
        raise ValueError(f"learner {name!r} ({found[0].value}) cannot be loaded: {error}") from None


def make_learner(spec: LearnerSpec, n: int, seeds, agent_ids, params: np.ndarray | None = None) -> Learner:
    """Build the learner `spec` names for n agents (rows) with these seeds and agent ids."""
    make = factory(spec.name)
    try:
        learner = make(n, seeds, agent_ids, params, **dict(spec.config))
    except TypeError as error:
        raise ValueError(f"learner {spec.name!r}: bad options {dict(spec.config)}: {error}") from None
    if learner.n != n:
        raise ValueError(f"learner {spec.name!r} built {learner.n} rows where {n} were asked for")
    return learner

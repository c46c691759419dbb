"""What the task layer needs from a domain, and the registry of domains.

A domain is an environment with gymnax's functional API plus three facts: the predicate names its
labels follow, how an observation becomes network input, and (optionally) a hand-placed start
state per abstract-graph node of its default spec (the authors' "teleport" starts). An env may
also give quantitative labels (`label_values`), for DiRL's dense edge reward. The engine
knows nothing of sub-tasks; everything about rewards lives in lsts_jax.episodes.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Callable

import jax


@dataclass(frozen=True)
class GoalSpec:
    """A goal predicate as hindsight relabelling (student/her.py) sees it: the predicate holds
    exactly when ``||achieved(obs) - obs[..., desired]|| < threshold``. The desired goal must be
    a slice of the observation vector, so that a relabelled goal can be written into it.
    `derive`, where given, recomputes what else in the observation is a function of the
    desired goal after it is written (Panda's pushing spot behind a cube, on the line from its
    goal), so that a relabelled observation is one the environment could have produced."""
    achieved: Callable[[jax.Array], jax.Array]   # obs [..., D] -> achieved goal [..., G]
    desired: slice                                # obs[..., desired]: the desired goal [..., G]
    threshold: float
    derive: Callable[[jax.Array], jax.Array] | None = None   # obs [..., D] -> obs [..., D]

    def substitute(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        """`obs` [..., D] with `goal` [..., G] as its desired goal (and `derive` applied)."""
        obs = obs.at[..., self.desired].set(goal)
        return obs if self.derive is None else self.derive(obs)


@dataclass(frozen=True)
class Domain:
    name: str
    env: Any                       # reset(key, params) / step_env(key, state, action, params)
    params: Any                    # env params pytree (static map, max steps, ...)
    predicates: tuple[str, ...]    # label order of env.labels(state, params) -> bool[P]
    spec: str                      # the domain's default specification (text syntax)
    num_actions: int               # discrete: how many actions; continuous: the dimension
    features: Callable[[Any], tuple[jax.Array, jax.Array]]  # obs -> (grid[H,W,C], extra[D])
    # teleport(key, node) -> env state at node `node` of the default spec's graph; None if the
    # domain has no hand-placed starts.
    teleport: Callable[[jax.Array, jax.Array], Any] | None = None
    # goals[predicate name]: how that predicate compares an achieved and a desired goal in the
    # observation; None (or a missing name) where hindsight relabelling does not apply.
    goals: dict[str, GoalSpec] | None = None
    continuous: bool = False       # actions in [-1, 1]^num_actions (a squashed Gaussian)
    notes: dict = field(default_factory=dict)

    def labels(self, state) -> jax.Array:
        return self.env.labels(state, self.params)

    @property
    def quantitative(self) -> bool:
        """The env also gives quantitative labels (`label_values`), which DiRL's dense edge
        reward needs; a domain without them can only use the sparse one."""
        return hasattr(self.env, "label_values")

    def label_values(self, state) -> jax.Array:
        """float32[P] in label order, > 0 exactly when the predicate holds (lsts_jax.tasks)."""
        return self.env.label_values(state, self.params)

    def reset(self, key):
        return self.env.reset(key, self.params)

    def observe(self, state):
        return self.env.get_obs(state, self.params)

    def step(self, key, state, action):
        """One step without auto-reset (gymnax's step_env): (obs, state, terminated)."""
        obs, state, _, terminated, _ = self.env.step_env(key, state, action, self.params)
        return obs, state, terminated


_REGISTRY: dict[str, Callable[..., Domain]] = {}


_CONTINUOUS: set[str] = set()


def register(name: str, continuous: bool = False):
    """Register a domain factory; `continuous` declares continuous actions, known without
    building the domain (whose engine may need an optional dependency)."""
    def deco(factory):
        _REGISTRY[name] = factory
        if continuous:
            _CONTINUOUS.add(name)
        return factory
    return deco


def is_continuous(name: str) -> bool:
    domain_names()
    return name in _CONTINUOUS


def make_domain(name: str, **kwargs) -> Domain:
    if name not in _REGISTRY:
        from . import domains  # noqa: F401  (registers the built-in domains)
    if name not in _REGISTRY:
        raise ValueError(f"unknown domain {name!r}; known domains: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](**kwargs)


def domain_parameters(name: str) -> list[str]:
    """The options (keyword arguments) of domain `name`'s factory."""
    domain_names()
    return list(inspect.signature(_REGISTRY[name]).parameters)


def domain_settings(name: str, options: dict) -> dict:
    """Every option of domain `name`'s factory with the value a run given `options` gets (the
    given ones over the factory's defaults): what a result file records, so that it says what
    ran after a default changes (Panda's did in session 41)."""
    domain_names()
    bound = inspect.signature(_REGISTRY[name]).bind_partial(**options)
    bound.apply_defaults()
    return dict(bound.arguments)


def domain_names() -> list[str]:
    from . import domains  # noqa: F401
    return sorted(_REGISTRY)

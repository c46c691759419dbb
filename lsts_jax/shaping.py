"""Potentials over reward-machine states for GSRS's shaping r' = r + gamma Phi(u') - Phi(u).

Both increase toward acceptance, so shaping pays for progress through the machine:

* ``distance`` (Camacho et al.): Phi(u) = -kappa d(u), d the fewest machine transitions from u to
  acceptance, d_max + 1 for the rejecting sink;
* ``value`` (the reward-machines repository's ablation): Phi(u) = V(u) from value iteration over
  the machine with reward 1 on entering acceptance and discount gamma_rs (0.9). That repository
  negates its V under its own reward convention; the sign here makes V a progress potential.

MachineView applies Phi(terminal) = 0.
"""

from __future__ import annotations

import numpy as np

from .spec.automaton import RewardMachine

POTENTIALS = ("distance", "value")


def distance_potential(rm: RewardMachine, kappa: float = 1.0) -> np.ndarray:
    d = rm.distance.astype(np.float64)
    reachable = d < rm.num_states
    d[~reachable] = d[reachable].max() + 1
    return -kappa * d


def value_potential(rm: RewardMachine, gamma: float = 0.9, tol: float = 1e-10) -> np.ndarray:
    accepting = np.isin(np.arange(rm.num_states), rm.accepting)
    entering = accepting[rm.delta] & ~accepting[:, None]      # [U, V]: this step accepts
    v = np.zeros(rm.num_states)
    while True:
        new = np.where(accepting, 0.0, np.where(entering, 1.0, gamma * v[rm.delta]).max(1))
        if np.abs(new - v).max() < tol:
            return new
        v = new


def potential(rm: RewardMachine, kind: str, kappa: float, gamma_rs: float) -> np.ndarray:
    if kind == "distance":
        return distance_potential(rm, kappa)
    if kind == "value":
        return value_potential(rm, gamma_rs)
    raise ValueError(f"potential must be one of {POTENTIALS}, got {kind!r}")

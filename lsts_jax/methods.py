"""The method registry: each method = a reward view (episodes.py) + a host Teacher per trial.

All methods share the Student (student/ppo.py), its interaction counter and the whole-task
success test from S0; they differ only in what the view rewards and what the teacher plans.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .episodes import GraphView, MachineView
from .teacher.base import SingleTaskTeacher
from .teacher.lsts import LSTSTeacher


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    make_view: Callable      # (domain, compiled, cfg) -> view
    make_teacher: Callable   # (view, compiled, cfg, trial_seed) -> Teacher
    max_learners: int | None = None   # policies trained at once (None: all); LSTS trains one
    # policies acting in one plan, from the graph (None: all); LSTS: a route plus its learner
    max_acting: Callable | None = None


def _graph_view(domain, compiled, cfg):
    return GraphView(domain, compiled, allocated=cfg.allocated, reset_mode=cfg.reset_mode)


def _lsts_teacher(continuing):
    def make(view, compiled, cfg, seed):
        return LSTSTeacher(compiled.graph, seed, alpha=cfg.alpha, epsilon=cfg.epsilon,
                           window=cfg.window, eta=cfg.eta, tau=cfg.tau, signal=cfg.signal,
                           sampler=cfg.sampler, budget=cfg.budget, reset_mode=cfg.reset_mode,
                           continuing=continuing)
    return make


def _single_teacher(view, compiled, cfg, seed):
    return SingleTaskTeacher(1, view.num_policies, cfg.eta, cfg.window, cfg.budget)


METHODS = {
    "lsts": Method("lsts", "LSTS: teacher-sampled sub-tasks of the abstract graph (paper)",
                   _graph_view, _lsts_teacher(False), max_learners=1,
                   max_acting=lambda graph: graph.depth),
    "lsts_ct": Method("lsts_ct", "LSTS^ct: LSTS continuing past the learner's node",
                      _graph_view, _lsts_teacher(True)),
    "lfs": Method("lfs", "learning from scratch on the whole task, reward-machine state in obs",
                  lambda d, c, cfg: MachineView(d, c, horizon=cfg.horizon),
                  _single_teacher),
}

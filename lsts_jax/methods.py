"""The method registry: each method = a reward view (episodes.py) + a host Teacher per trial.

All methods share the Student (student/ppo.py), its interaction counter and the whole-task
success test from S0; they differ only in what the view rewards and what the teacher plans.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .episodes import GraphView, MachineView
from .shaping import potential
from .student.qrm import QRMStudent
from .teacher.base import SingleTaskTeacher
from .teacher.dirl import DiRLTeacher
from .teacher.lsts import LSTSTeacher
from .teacher.tscl import TSCLTeacher


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    make_view: Callable      # (domain, compiled, cfg) -> view
    make_teacher: Callable   # (view, compiled, cfg, trial_seed) -> Teacher
    max_learners: int | None = None   # policies trained at once (None: all); LSTS trains one
    # policies acting in one plan, from the graph (None: all); LSTS: a route plus its learner
    max_acting: Callable | None = None
    # (domain, view, ppo config, run config, **limits) -> Student; None: the PPO Student
    make_student: Callable | None = None
    # whether --edge-budget changes its numbers (DiRL's budget per edge, DiRL^c's cap): a
    # saved table row of any other method is reused whatever edge budget a table names
    uses_edge_budget: bool = False


def edge_eta(cfg, graph) -> float:
    """The success threshold of one edge's convergence test: eta itself (the authors' code),
    or with `eta_per_path` eta ** (1 / depth), so that a path of converged edges reaches a final
    node with probability about eta (the paper's problem statement, property (ii))."""
    return cfg.eta ** (1.0 / graph.depth) if cfg.eta_per_path else cfg.eta


def _allocated(domain, cfg) -> int:
    return cfg.allocated or domain.notes.get("allocated", 100)


def whole_task_horizon(domain, compiled, cfg) -> int:
    """`--horizon`, or the larger of 500 and depth x allocated: a whole-task method never gets
    fewer steps than a graph method's chain of sub-tasks may take (search and rescue: 5 x 500)."""
    return cfg.horizon or max(500, compiled.graph.depth * _allocated(domain, cfg))


def _graph_view(domain, compiled, cfg, edge_policies="per_edge"):
    """Sub-task episodes with `--edge-reward` (any graph method; DiRL's is dense) and, as LSTS
    and DiRL train and freeze edges one by one, one policy per edge unless told otherwise."""
    allocated = _allocated(domain, cfg)
    return GraphView(domain, compiled, allocated=allocated, reset_mode=cfg.reset_mode,
                     buffer_size=cfg.reached_buffer, edge_policies=edge_policies,
                     edge_reward=cfg.edge_reward, gamma=cfg.gamma)


def _tscl_view(domain, compiled, cfg):
    """TSCL's Student: one task-conditioned network (the paper's) or one policy per edge."""
    return _graph_view(domain, compiled, cfg, cfg.tscl_policy)


def _lsts_teacher(continuing):
    def make(view, compiled, cfg, seed):
        return LSTSTeacher(compiled.graph, seed, alpha=cfg.alpha, epsilon=cfg.epsilon,
                           window=cfg.window, eta=edge_eta(cfg, compiled.graph), tau=cfg.tau,
                           signal=cfg.signal,
                           sampler=cfg.sampler, budget=cfg.budget, reset_mode=cfg.reset_mode,
                           continuing=continuing)
    return make


def _single_teacher(view, compiled, cfg, seed):
    return SingleTaskTeacher(1, view.num_policies, cfg.eta, cfg.window, cfg.budget)


def _machine_view(machine_in_obs, shaped=False, policy_per_state=False):
    def make(domain, compiled, cfg):
        rm = compiled.reward_machine
        shaping = potential(rm, cfg.potential, cfg.kappa, cfg.gamma_rs) if shaped else None
        return MachineView(domain, compiled, horizon=whole_task_horizon(domain, compiled, cfg),
                           machine_in_obs=machine_in_obs,
                           policy_per_state=policy_per_state, shaping=shaping, gamma=cfg.gamma)
    return make


def _qrm_student(domain, view, ppo, cfg, **limits):
    return QRMStudent(domain, view, ppo, importance_weight=cfg.qrm_is, **limits)


def _dirl_teacher(convergent):
    def make(view, compiled, cfg, seed):
        return DiRLTeacher(compiled.graph, edge_budget=cfg.edge_budget, convergent=convergent,
                           eta=edge_eta(cfg, compiled.graph), window=cfg.window,
                           eval_segments=cfg.eval_segments,
                           budget=cfg.budget, reset_mode=cfg.reset_mode)
    return make


def _tscl_teacher(view, compiled, cfg, seed):
    return TSCLTeacher(compiled.graph, seed, variant=cfg.tscl_variant,
                       selection=cfg.tscl_selection, eta=edge_eta(cfg, compiled.graph),
                       window=cfg.window,
                       budget=cfg.budget, reset_mode=cfg.reset_mode)


def _depth(graph):
    return graph.depth


METHODS = {
    "lsts": Method("lsts", "LSTS: teacher-sampled sub-tasks of the abstract graph (paper)",
                   _graph_view, _lsts_teacher(False), max_learners=1, max_acting=_depth),
    "lsts_ct": Method("lsts_ct", "LSTS^ct: LSTS continuing past the learner's node",
                      _graph_view, _lsts_teacher(True)),
    "dirl": Method("dirl", "DiRL: Dijkstra over the graph, a fixed budget per edge; the sparse "
                   "LSTS edge reward or DiRL's dense one (--edge-reward)",
                   _graph_view, _dirl_teacher(False), max_learners=1, max_acting=_depth,
                   uses_edge_budget=True),
    "dirl_c": Method("dirl_c", "DiRL^c: DiRL, each edge until the LSTS convergence test",
                     _graph_view, _dirl_teacher(True), max_learners=1, max_acting=_depth,
                     uses_edge_budget=True),
    "tscl": Method("tscl", "TSCL: learning-progress curriculum over every edge, no graph "
                   "guidance; one shared edge-conditioned policy (the paper's) or one per edge "
                   "(--tscl-policy)", _tscl_view, _tscl_teacher,
                   max_learners=1, max_acting=_depth),
    # LFS's observation carries no machine state: every built-in domain shows progress in
    # its own observation (held items, open doors, object positions), BASELINES.md's rule.
    "lfs": Method("lfs", "learning from scratch: PPO on the whole task, sparse reward",
                  _machine_view(machine_in_obs=False), _single_teacher),
    "rm_ppo": Method("rm_ppo", "QRM variant A: PPO on observation + reward-machine state",
                     _machine_view(machine_in_obs=True), _single_teacher),
    "qrm": Method("qrm", "QRM variant B: a policy bank, one head per machine state, every step "
                  "relabelled for every head", _machine_view(False, policy_per_state=True),
                  _single_teacher, make_student=_qrm_student),
    "gsrs": Method("gsrs", "GSRS: automaton-distance potential shaping, machine state in obs",
                   _machine_view(machine_in_obs=True, shaped=True), _single_teacher),
}

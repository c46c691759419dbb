"""The run loop: compiled chunks on device, one host Teacher per trial, trusted run files.

Every teacher step: one call of the jitted, trial-vmapped `train_chunk` (all trials at once),
one device->host copy of the few numbers the teachers read, the teachers' updates, the next
plans (fixed-shape arrays: no recompiles), a metrics line per trial. Trials that finished keep
running frozen plans (nothing trains, their counters are ignored) until at most half of the
running batch is still learning; then the batch is compacted to the live trials (`compact`,
on by default): one recompile per halving, so a slow trial does not make every finished one
run with it. The parked carries return for evaluation and checkpoints. Checkpoints hold teacher
states, student parameters, optimiser states, env states and RNG keys; `--resume` restores them
and ends with the same summary.json as an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import checkpoints, runio
from .config import RunConfig
from .domain import domain_settings, make_domain
from .episodes import GraphView, Plan
from .methods import METHODS
from .sharding import place, trial_sharding
from .spec import compile_spec
from .student.her import HERStudent
from .student.ppo import Student
from .teacher.base import ChunkResult, HostPlan


class CurveSchedule:
    """The teacher steps with a whole-task curve point: every `every` steps, or with `growth`
    g > 1 at p_{n+1} = max(p_n + every, ceil(g * p_n)) from p_0 = every. A geometric schedule
    keeps the early curve (where converging methods finish) dense and evaluates a method that
    runs to a 5e7 budget about a hundred times instead of thousands. A function of the step
    alone, so a resumed run evaluates where an uninterrupted one would."""

    def __init__(self, every: int, growth: float = 1.0):
        self.every, self.growth = every, growth

    def __contains__(self, step: int) -> bool:
        if not self.every or step < self.every:
            return False
        if self.growth == 1.0:
            return step % self.every == 0
        p = self.every
        while p < step:
            p = max(p + self.every, math.ceil(self.growth * p))
        return p == step


def _same_plans(a: Plan, b: Plan | None) -> bool:
    return b is not None and all(np.array_equal(x, y) for x, y in
                                 zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _stack(plans: list[HostPlan]) -> Plan:
    return Plan(np.stack([p.edge_probs for p in plans]),
                np.stack([p.trainable for p in plans]),
                np.array([p.start_node for p in plans], np.int32))


class Run:
    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        self.started, self.wall_before = time.perf_counter(), 0.0
        self.checkpointed = self.started   # when the last checkpoint was written
        self.domain = make_domain(cfg.domain, **cfg.domain_kwargs())
        if "cpu_warning" in self.domain.notes and jax.default_backend() == "cpu":
            print(self.domain.notes["cpu_warning"], file=sys.stderr)
        if not cfg.spec and "default_spec_note" in self.domain.notes:
            print(self.domain.notes["default_spec_note"], file=sys.stderr)
        self.compiled = compile_spec(cfg.spec or self.domain.spec, self.domain.predicates,
                                     cfg.any_order)
        method = METHODS[cfg.method]
        self.view = method.make_view(self.domain, self.compiled, cfg)
        limits = {"max_learners": method.max_learners,
                  "max_acting": method.max_acting and method.max_acting(self.compiled.graph)}
        if cfg.learner == "her":
            self.student = HERStudent(self.domain, self.view, cfg.her(), **limits)
        elif method.make_student is None:
            self.student = Student(self.domain, self.view, cfg.ppo(), **limits)
        else:
            self.student = method.make_student(self.domain, self.view, cfg.ppo(), cfg, **limits)
        seeds = np.random.SeedSequence(cfg.seed).spawn(cfg.trials)
        self.trial_seeds = [int(s.generate_state(1)[0]) for s in seeds]
        self.teachers = [method.make_teacher(self.view, self.compiled, cfg, s)
                         for s in self.trial_seeds]
        keys = jnp.stack([jax.random.PRNGKey(s) for s in self.trial_seeds])
        self._checked = None                   # the last plans that passed check_plans
        self.live = list(range(cfg.trials))   # trials in the running batch, in order
        self.parked = None                     # the full carry once the batch is compacted
        self.sharding = self._sharding(cfg.trials)
        self._start = (keys, self._plans())   # what the initial carry is built from
        self.carry = place(self.student.init_trials(*self._start), self.sharding)
        self._chunks = {}                      # compiled chunks by (train, sharding)
        self.step = 0
        self.curves: list[dict] = []
        self.eval_curve: list[dict] = []       # whole-task success from S0 every eval_every
        self._eval_steps = CurveSchedule(cfg.eval_every, cfg.eval_growth)
        self.out = cfg.out_dir

    def _chunk(self, train: bool, sharding):
        """The compiled chunk (training or evaluation) for a batch placed by `sharding`."""
        if (train, sharding) not in self._chunks:
            self._chunks[train, sharding] = self.student.compiled_chunk(train, sharding)
        return self._chunks[train, sharding]

    def _sharding(self, num_trials: int):
        return trial_sharding(num_trials) if self.cfg.shard else None

    def _plans(self, which: str = "plan", trials=None) -> Plan:
        """The teachers' next plans (of the running batch, or of `trials`), stacked on the
        trial axis and placed like the carry."""
        trials = self.live if trials is None else trials
        plans = _stack([getattr(self.teachers[i], which)() for i in trials])
        if not _same_plans(plans, self._checked):    # teachers replan rarely: check new plans
            self.student.check_plans(plans)            # (eager JAX: a few ms a step on a GPU)
            self._checked = plans
        return place(jax.tree.map(jnp.asarray, plans), self._sharding(len(trials)))

    def full_carry(self):
        """The carry of every trial (host arrays): the running batch over the parked ones."""
        part = jax.device_get(self.carry)
        if self.parked is None:
            return part

        def put(full, run):
            out = np.array(full)
            out[self.live] = run
            return out
        return jax.tree.map(put, self.parked, part)

    def _running(self, full, live):
        """Make `live` the running batch, cut from the full (host) carry `full`."""
        self.live = list(live)
        self.parked = None if len(self.live) == self.cfg.trials else full
        self.sharding = self._sharding(len(self.live))
        self.carry = place(jax.tree.map(lambda x: jnp.asarray(np.asarray(x)[self.live]), full),
                           self.sharding)

    def _compact(self):
        live = [i for i in self.live if not self.teachers[i].done]
        if self.cfg.compact and live and len(live) <= len(self.live) // 2:
            self._running(self.full_carry(), live)

    # ------------------------------------------------------------------ checkpoints
    def _ckpt_path(self):
        return os.path.join(self.out, "checkpoints", "last.pkl")

    def elapsed(self) -> float:
        """Wall seconds of this run so far, compiles included, over every resumed part."""
        return self.wall_before + time.perf_counter() - self.started

    def _checkpoint_due(self) -> bool:
        """Every checkpoint_every teacher steps, and also once checkpoint_seconds of wall
        time have passed since the last checkpoint (or the run's start): a row whose steps
        are slow, or that converges before its first step-count checkpoint, still leaves one."""
        cfg = self.cfg
        by_steps = cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0
        by_time = (cfg.checkpoint_seconds
                   and time.perf_counter() - self.checkpointed >= cfg.checkpoint_seconds)
        return bool(by_steps or by_time)

    def save_checkpoint(self):
        self.checkpointed = time.perf_counter()
        initial = self._initial_carry()
        state = {"step": self.step, "wall_s": self.elapsed(),
                 "carry": self._without_dead_training_state(self.full_carry(), initial),
                 "live": self.live,
                 "teachers": [t.state_dict() for t in self.teachers], "curves": self.curves,
                 "eval_curve": self.eval_curve,
                 "config": self.cfg.to_dict()}
        os.makedirs(os.path.dirname(self._ckpt_path()), exist_ok=True)
        runio.write_bytes(self._ckpt_path(), checkpoints.encode(
            state, initial, self.student.checkpoint_reference))

    def _frozen_policies(self) -> np.ndarray:
        """bool[trials, policies]: the policies no teacher trains again, all of a finished
        trial's and, where each task has its own policy, its teacher's frozen tasks."""
        mask = np.zeros((self.cfg.trials, self.student.num_policies), bool)
        own = isinstance(self.view, GraphView) and not self.view.shared
        for i, teacher in enumerate(self.teachers):
            if teacher.done:
                mask[i] = True
            elif own:
                mask[i, teacher.frozen()] = True
        return mask

    def _without_dead_training_state(self, carry, initial):
        """`carry` (host) with the Student's training state of frozen policies (optimiser
        moments, HER's target networks) as it began: nothing reads it again, and stored as its
        initial value it costs a checkpoint nothing (a Panda edge's Adam moments and targets
        are about 3 MB a trial, a search-and-rescue edge's moments 0.45 MB). A resumed run
        goes on exactly as an uninterrupted one (tests/test_run.py)."""
        mask = self._frozen_policies()

        def reset(now, start):
            now, start = np.asarray(now), np.asarray(start)
            if now.shape[:2] != mask.shape:
                raise ValueError(f"training state {now.shape} is not [trials, policies, ...]")
            if now.ndim == 2:     # a scalar per policy (Adam's step count): kept, it is small
                return now        # and benchmarks/same_policies.py reports it
            return np.where(mask.reshape(mask.shape + (1,) * (now.ndim - 2)), start, now)
        if not mask.any():
            return carry
        return carry.replace(**{name: jax.tree.map(reset, getattr(carry, name),
                                                   getattr(initial, name))
                                for name in self.student.training_state})

    def _initial_carry(self):
        """The carry every trial started from (host arrays), rebuilt from the seeds: what a
        checkpoint is stored against (lsts_jax.checkpoints)."""
        return jax.device_get(self.student.init_trials(*self._start))

    def read_checkpoint(self, run_dir: str) -> dict:
        """The state of `run_dir`'s last checkpoint, its carry rebuilt on this run's initial
        carry; nothing else happens (`load_checkpoint` resumes from it,
        benchmarks/same_policies.py compares two)."""
        path = os.path.join(run_dir, "checkpoints", "last.pkl")
        try:
            with open(path, "rb") as f:
                return checkpoints.decode(f.read(), self._initial_carry(),
                                          self.student.checkpoint_reference)
        except (OSError, ValueError) as err:
            raise ValueError(f"no usable checkpoint at {path} ({err})") from None

    def load_checkpoint(self, run_dir: str):
        try:
            state = self.read_checkpoint(run_dir)
        except ValueError as err:
            raise ValueError(f"--resume: {err}") from None
        self.step, self.curves = state["step"], state["curves"]
        self.wall_before = state.get("wall_s", 0.0)
        self.eval_curve = state["eval_curve"]
        self._running(state["carry"], state["live"])
        for t, s in zip(self.teachers, state["teachers"]):
            t.load_state_dict(s)
        # metrics.jsonl may hold lines past the checkpoint: keep only those before it
        metrics = os.path.join(self.out, "metrics.jsonl")
        if os.path.exists(metrics):
            lines = [ln for ln in open(metrics) if ln.strip()]
            kept = [ln for ln in lines if json.loads(ln)["step"] <= self.step]
            runio.write_bytes(metrics, "".join(kept).encode())

    # ------------------------------------------------------------------ the loop
    def _results(self, stats, carry) -> list[ChunkResult]:
        s, window, count = jax.device_get((stats, carry.outcomes, carry.out_head))
        steps = s.learner_steps + s.prefix_steps
        return [ChunkResult(s.segments[i], s.successes[i], s.return_sum[i], window[i], count[i],
                            float(s.episodes[i]), float(s.episode_successes[i]), int(steps[i]))
                for i in range(len(self.live))]

    def train(self, stop_after: int | None = None):
        """Teacher steps until every trial is done (or `stop_after` steps, for tests)."""
        cfg = self.cfg
        os.makedirs(self.out, exist_ok=True)
        metrics = os.path.join(self.out, "metrics.jsonl")
        t0, taken = time.time(), 0
        while not all(t.done for t in self.teachers):
            if stop_after is not None and taken >= stop_after:
                return False
            edges = [getattr(t, "edge", 0) for t in self.teachers]
            chunk = self._chunk(True, self.sharding)
            self.carry, stats = chunk(self.carry, self._plans())
            self.step += 1
            taken += 1
            records = []
            for i, r in zip(self.live, self._results(stats, self.carry)):
                t = self.teachers[i]
                if t.done:
                    continue
                t.observe(r)
                rates = r.rates.tolist()
                rec = {"step": self.step, "trial": i, "edge": int(edges[i]),
                       "interactions": t.interactions, "success": rates,
                       "episode_success": r.episode_successes / max(r.episodes, 1.0),
                       "q": np.asarray(getattr(t, "q", [])).round(4).tolist(),
                       "converged": t.converged, "done": t.done}
                records.append(rec)
                self.curves.append({"trial": i, "interactions": t.interactions,
                                    "success": rates})
            runio.append_jsonl(metrics, records)
            if cfg.progress:
                self._progress(time.time() - t0)
            self._compact()
            if self.step in self._eval_steps:
                self._curve_point()
            if self._checkpoint_due():
                self.save_checkpoint()
        if cfg.progress:
            print(file=sys.stderr)
        return True

    def _progress(self, elapsed):
        parts = []
        for i, t in enumerate(self.teachers):
            mark = "done" if t.done else f"e{getattr(t, 'edge', 0)}"
            parts.append(f"{i}:{mark}@{t.interactions / 1e6:.2f}M")
        line = f"\rstep {self.step} {elapsed:6.0f}s  " + " ".join(parts)
        print(line[:200], end="", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, episodes: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whole-task success from S0 of each trial's answer, over >= `episodes` (default
        eval_episodes) episodes, sampling actions as in training (argmax policies can loop
        forever on a no-op in these deterministic grids; the HER Student acts without
        exploration noise). Returns per trial (success rate, evaluation interactions, and per
        task (edge) the success rate of its segments: float[T, num_tasks], NaN where it never
        acted)."""
        everyone = range(self.cfg.trials)
        carry = place(jax.tree.map(jnp.asarray, self.full_carry()),
                      self._sharding(self.cfg.trials))
        return self._evaluate(carry, everyone, episodes or self.cfg.eval_episodes)

    def _curve_point(self):
        """One point of the whole-task success curve. Only the running batch is evaluated, on
        its device carry (no host round trip): a parked trial is done, its policies frozen,
        so it keeps its last point."""
        last = self.eval_curve[-1]["success"] if self.eval_curve else [0.0] * self.cfg.trials
        success = np.array(last)
        success[self.live] = self._evaluate(self.carry, self.live, self.cfg.curve_episodes)[0]
        self.eval_curve.append({"step": self.step, "success": success.tolist(),
                                "interactions": [t.interactions for t in self.teachers]})

    def _evaluate(self, carry, trials, episodes: int):
        """`evaluate` of `trials` on their `carry` (not donated: training goes on from it
        unchanged). The batch runs until its slowest trial has `episodes`; each trial's figures
        are its own first chunks that reach `episodes`, a function of that trial alone."""
        plan = self._plans("eval_plan", trials)   # a new plan restarts episodes from S0
        chunk = self._chunk(False, self._sharding(len(trials)))
        eps, wins, steps = (np.zeros(len(trials)) for _ in range(3))
        segments, seg_wins = (np.zeros((len(trials), self.view.num_tasks))
                              for _ in range(2))
        while eps.min() < episodes:
            carry, s = chunk(carry, plan)
            s = jax.device_get(s)
            # a trial counts its own chunks until it has `episodes`, and no more: the ones
            # after would make its rate depend on how long its neighbours' episodes run
            counting = eps < episodes
            eps += np.where(counting, s.episodes, 0.0)
            wins += np.where(counting, s.episode_successes, 0.0)
            steps += np.where(counting, s.eval_steps, 0.0)
            segments += np.where(counting[:, None], s.segments, 0.0)
            seg_wins += np.where(counting[:, None], s.successes, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return wins / eps, steps, seg_wins / segments

    # ------------------------------------------------------------------ files
    def write_outputs(self):
        success, eval_steps, edge_success = self.evaluate()
        cfg = self.cfg
        trials = []
        for i, t in enumerate(self.teachers):
            s = t.summary()
            acted = np.flatnonzero(~np.isnan(edge_success[i]))
            trials.append({"seed": self.trial_seeds[i], "converged": bool(t.converged),
                           "interactions": int(t.interactions),
                           "final_success": float(success[i]),
                           "eval_interactions": int(eval_steps[i]),
                           "eval_policy_success": {self.view.task_name(k): float(edge_success[i, k])
                                                   for k in acted},
                           "path": s.get("path", []),
                           **{k: v for k, v in s.items()
                              if k not in ("converged", "interactions", "path")}})
        inter = np.array([t["interactions"] for t in trials], float)
        fs = np.array([t["final_success"] for t in trials])
        options = cfg.domain_kwargs()
        summary = {"domain": cfg.domain, "method": cfg.method,
                   "settings": {"domain_options": options,
                                # with the factory's defaults: what ran, whatever they become
                                "domain_settings": domain_settings(cfg.domain, options),
                                "reset_mode": cfg.reset_mode,
                                # reached mode's stored states per node (None: not stored)
                                "reached_buffer": (cfg.reached_buffer
                                                   if cfg.reset_mode == "reached" else None),
                                "allocated": getattr(self.view, "allocated", None),
                                "horizon": getattr(self.view, "horizon", None),
                                "edge_policies": getattr(self.view, "edge_policies", None),
                                "edge_reward": getattr(self.view, "edge_reward", None),
                                "student": cfg.learner,
                                "network": (cfg.ppo().network
                                            if cfg.learner == "ppo" else
                                            f"mlp {list(cfg.her().hidden)} ({cfg.her_algo})"),
                                "chunk_interactions": cfg.chunk_interactions,
                                "unroll": cfg.unroll,
                                "signal": cfg.signal, "eta": cfg.eta,
                                "eta_per_path": cfg.eta_per_path, "window": cfg.window,
                                "budget": cfg.budget,
                                "spec": cfg.spec or self.domain.spec,
                                "any_order": cfg.any_order,
                                # graph edges trained as sub-tasks; None: the whole task
                                "sub_tasks": (self.view.num_tasks
                                              if isinstance(self.view, GraphView) else None),
                                # the edges whose transitions HER relabels (HER only)
                                "relabelled": self._relabelled_edges()},
                   "trials": trials,
                   "interactions_mean": float(inter.mean()), "interactions_sd": float(inter.std()),
                   "final_success_mean": float(fs.mean()), "final_success_sd": float(fs.std()),
                   "eval_interactions_mean": float(eval_steps.mean()),
                   "wall_s": round(self.elapsed(), 1)}
        runio.write_json(os.path.join(self.out, "summary.json"), summary)
        self._write_curves()
        self._plots(summary)
        return summary

    def _relabelled_edges(self) -> list[str] | None:
        """The task names of the policies that the HER Student relabels; None for others."""
        if not hasattr(self.student, "relabelled_policies"):
            return None
        return [self.view.task_name(k)
                for k in np.flatnonzero(self.student.relabelled_policies())]

    def _write_curves(self):
        k = self.view.num_tasks
        arrays = {}
        for i in range(self.cfg.trials):
            rows = [c for c in self.curves if c["trial"] == i]
            arrays[f"trial{i}_interactions"] = np.array([c["interactions"] for c in rows])
            arrays[f"trial{i}_success"] = np.array([c["success"] for c in rows]).reshape(-1, k)
        if self.eval_curve:
            arrays["eval_interactions"] = np.array([c["interactions"] for c in self.eval_curve])
            arrays["eval_success"] = np.array([c["success"] for c in self.eval_curve])
        runio.write_npz(os.path.join(self.out, "curves.npz"), **arrays)

    def _plots(self, summary):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .spec.graph import atomic_savefig
        plots = os.path.join(self.out, "plots")
        os.makedirs(plots, exist_ok=True)
        edges = self.compiled.graph.edges
        fig, ax = plt.subplots(figsize=(7, 4))
        rows = [c for c in self.curves if c["trial"] == 0]
        if rows:
            x = np.array([c["interactions"] for c in rows])
            y = np.array([c["success"] for c in rows])
            for k in range(y.shape[1]):
                label = (f"q{edges[k].src}->q{edges[k].dst}" if isinstance(self.view, GraphView)
                         else f"policy {k}")   # curves are per task: edges for graph methods
                ax.plot(x, y[:, k], label=label)
            for n in summary["trials"][0].get("converged_at", {}).values():
                ax.axvline(n, ls="--", color="0.5", lw=0.8)
        ax.set_xlabel("interactions")
        ax.set_ylabel("success (last W episodes)")
        ax.set_title(f"{self.cfg.method} on {self.cfg.domain}, trial 0")
        ax.legend(fontsize=7)
        atomic_savefig(fig, os.path.join(plots, "curves.png"))
        plt.close(fig)
        path = summary["trials"][0]["path"]
        ids = [i for i, e in enumerate(edges) if [e.src, e.dst] in path]
        self.compiled.graph.draw_png(os.path.join(plots, "dag.png"), highlight=ids,
                                     title="chosen path (trial 0) in red")


def run(cfg: RunConfig, resume: str | None = None) -> dict:
    r = Run(cfg)
    os.makedirs(r.out, exist_ok=True)
    earlier = None        # the provenance of the calls before a resume: its devices go on
    if resume:
        r.load_checkpoint(resume)
        recorded = os.path.join(resume, "config.json")
        if os.path.exists(recorded):
            with open(recorded) as f:
                earlier = json.load(f)
    else:
        metrics = os.path.join(r.out, "metrics.jsonl")
        if os.path.exists(metrics):
            os.unlink(metrics)
    runio.write_json(os.path.join(r.out, "config.json"),
                     {"config": cfg.to_dict(), **runio.provenance(),
                      "devices": runio.device_history(earlier), "trial_seeds": r.trial_seeds})
    r.train()
    return r.write_outputs()

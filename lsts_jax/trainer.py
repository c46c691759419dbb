"""The run loop: compiled chunks on device, one host Teacher per trial, trusted run files.

Every teacher step: one call of the jitted, trial-vmapped `train_chunk` (all trials at once),
one device->host copy of the few numbers the teachers read, the teachers' updates, the next
plans (fixed-shape arrays: no recompiles), a metrics line per trial. Trials that finished keep
running frozen plans (nothing trains, their counters are ignored) until all are done: the
program's shapes never change. Checkpoints hold teacher states, student parameters, optimiser
states, env states and RNG keys; `--resume` restores them and ends with the same summary.json
as an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import runio
from .config import RunConfig
from .domain import make_domain
from .episodes import Plan
from .methods import METHODS
from .sharding import place, trial_sharding
from .spec import compile_spec
from .student.ppo import Student
from .teacher.base import ChunkResult, HostPlan, window_rate


def _stack(plans: list[HostPlan]) -> Plan:
    return Plan(np.stack([p.edge_probs for p in plans]),
                np.stack([p.trainable for p in plans]),
                np.array([p.start_node for p in plans], np.int32))


class Run:
    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        self.domain = make_domain(cfg.domain, **({"map": cfg.map}
                                                 if cfg.domain == "gridworld" else {}))
        self.compiled = compile_spec(cfg.spec or self.domain.spec, self.domain.predicates)
        method = METHODS[cfg.method]
        self.view = method.make_view(self.domain, self.compiled, cfg)
        self.student = Student(self.domain, self.view, cfg.ppo(), method.max_learners,
                               method.max_acting and method.max_acting(self.compiled.graph))
        seeds = np.random.SeedSequence(cfg.seed).spawn(cfg.trials)
        self.trial_seeds = [int(s.generate_state(1)[0]) for s in seeds]
        self.teachers = [method.make_teacher(self.view, self.compiled, cfg, s)
                         for s in self.trial_seeds]
        keys = jnp.stack([jax.random.PRNGKey(s) for s in self.trial_seeds])
        self.sharding = trial_sharding(cfg.trials) if cfg.shard else None
        self.carry = place(self.student.init_trials(keys, self._plans()), self.sharding)
        self.chunk = self.student.compiled_chunk(train=True)
        self.step = 0
        self.curves: list[dict] = []
        self.out = cfg.out_dir

    def _plans(self, which: str = "plan") -> Plan:
        """The teachers' next plans, stacked on the trial axis and placed like the carry."""
        plans = _stack([getattr(t, which)() for t in self.teachers])
        self.student.check_plans(plans)
        return place(jax.tree.map(jnp.asarray, plans), self.sharding)

    # ------------------------------------------------------------------ checkpoints
    def _ckpt_path(self):
        return os.path.join(self.out, "checkpoints", "last.pkl")

    def save_checkpoint(self):
        state = {"step": self.step, "carry": jax.device_get(self.carry),
                 "teachers": [t.state_dict() for t in self.teachers], "curves": self.curves,
                 "config": self.cfg.to_dict()}
        os.makedirs(os.path.dirname(self._ckpt_path()), exist_ok=True)
        runio.write_bytes(self._ckpt_path(), pickle.dumps(state))

    def load_checkpoint(self, run_dir: str):
        path = os.path.join(run_dir, "checkpoints", "last.pkl")
        try:
            with open(path, "rb") as f:
                state = pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError) as err:
            raise ValueError(f"--resume: no usable checkpoint at {path} ({err})") from None
        self.step, self.curves = state["step"], state["curves"]
        self.carry = place(jax.tree.map(jnp.asarray, state["carry"]), self.sharding)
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
                for i in range(self.cfg.trials)]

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
            self.carry, stats = self.chunk(self.carry, self._plans())
            self.step += 1
            taken += 1
            records = []
            for i, (t, r) in enumerate(zip(self.teachers, self._results(stats, self.carry))):
                if t.done:
                    continue
                t.observe(r)
                rates = [window_rate(r, k, cfg.window)[0]
                         for k in range(self.view.num_policies)]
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
            if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0:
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
    def evaluate(self) -> tuple[np.ndarray, np.ndarray]:
        """Whole-task success from S0 of each trial's answer, over >= eval_episodes episodes,
        sampling actions as in training (argmax policies can loop forever on a no-op in these
        deterministic grids). Returns (success rate, evaluation interactions) per trial."""
        plan = self._plans("eval_plan")
        carry = jax.tree.map(jnp.copy, self.carry)  # a new plan restarts episodes from S0
        chunk = self.student.compiled_chunk(train=False)
        eps = np.zeros(self.cfg.trials)
        wins = np.zeros(self.cfg.trials)
        steps = np.zeros(self.cfg.trials)
        while eps.min() < self.cfg.eval_episodes:
            carry, s = chunk(carry, plan)
            s = jax.device_get(s)
            eps += s.episodes
            wins += s.episode_successes
            steps += s.eval_steps
        return wins / eps, steps

    # ------------------------------------------------------------------ files
    def write_outputs(self):
        success, eval_steps = self.evaluate()
        cfg = self.cfg
        trials = []
        for i, t in enumerate(self.teachers):
            s = t.summary()
            trials.append({"seed": self.trial_seeds[i], "converged": bool(t.converged),
                           "interactions": int(t.interactions),
                           "final_success": float(success[i]),
                           "eval_interactions": int(eval_steps[i]),
                           "path": s.get("path", []),
                           **{k: v for k, v in s.items()
                              if k not in ("converged", "interactions", "path")}})
        inter = np.array([t["interactions"] for t in trials], float)
        fs = np.array([t["final_success"] for t in trials])
        summary = {"domain": cfg.domain, "method": cfg.method,
                   "settings": {"map": cfg.map, "reset_mode": cfg.reset_mode,
                                "allocated": cfg.allocated,
                                "network": f"{cfg.torso} {list(cfg.hidden)}",
                                "chunk_interactions": cfg.chunk_interactions,
                                "signal": cfg.signal, "eta": cfg.eta, "window": cfg.window,
                                "budget": cfg.budget,
                                "spec": cfg.spec or self.domain.spec},
                   "trials": trials,
                   "interactions_mean": float(inter.mean()), "interactions_sd": float(inter.std()),
                   "final_success_mean": float(fs.mean()), "final_success_sd": float(fs.std()),
                   "eval_interactions_mean": float(eval_steps.mean())}
        runio.write_json(os.path.join(self.out, "summary.json"), summary)
        self._write_curves()
        self._plots(summary)
        return summary

    def _write_curves(self):
        k = self.view.num_policies
        arrays = {}
        for i in range(self.cfg.trials):
            rows = [c for c in self.curves if c["trial"] == i]
            arrays[f"trial{i}_interactions"] = np.array([c["interactions"] for c in rows])
            arrays[f"trial{i}_success"] = np.array([c["success"] for c in rows]).reshape(-1, k)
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
                label = (f"q{edges[k].src}->q{edges[k].dst}" if self.cfg.method.startswith("lsts")
                         else f"policy {k}")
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
    if resume:
        r.load_checkpoint(resume)
    else:
        metrics = os.path.join(r.out, "metrics.jsonl")
        if os.path.exists(metrics):
            os.unlink(metrics)
    runio.write_json(os.path.join(r.out, "config.json"),
                     {"config": cfg.to_dict(), **runio.provenance(),
                      "trial_seeds": r.trial_seeds})
    r.train()
    return r.write_outputs()

"""Run configuration: one flat dataclass; every field is a CLI flag and may come from a file.

`parse_config(argv)` reads `--preset NAME` (lsts_jax/presets.py) first, then `--config FILE`
(YAML or JSON), then the flags, each overriding what came before.
Unknown options and bad values raise ConfigError with one sentence naming the option; the CLI
prints it and exits 2. Defaults say where they come from (paper, authors' code, or here).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from dataclasses import dataclass, field, fields
from typing import get_type_hints

from .episodes import EDGE_POLICIES, EDGE_REWARDS, REACHED_BUFFER, RESET_MODES
from .presets import PRESETS, preset
from .spec import ANY_ORDER_FORMS
from .student.her import HERConfig
from .student.ppo import PPOConfig

_PPO = PPOConfig()
_HER = HERConfig()

HELP = {"edge_reward": "sub-task reward of the graph methods: sparse (LSTS's, on reaching) or "
                       "dense (DiRL's: shaping toward the reach predicate and a sticky safety "
                       "penalty; needs a domain with quantitative predicate values)",
        "tscl_policy": "TSCL's Student: shared (one network for every edge, the edge's one-hot "
                       "in its input: the paper's) or per_edge (one policy per edge)",
        "recurrent": "GRU units after each torso of the PPO Student's networks, for partially "
                     "observable domains (0: feed-forward); minibatches then split the envs",
        "reached_buffer": "reached mode: states stored per abstract node, the last that "
                          "arrived there; a node's out-edges train from them once its "
                          "in-edges are learnt, so too few overfit their layouts",
        "unroll": "loop bodies per iteration of the PPO Student's scans: on a GPU each loop "
                  "iteration costs a launch, so unrolling runs the same numbers faster (16: "
                  "1.26x at 10 trials x 16 envs on an H200, for 40 s more compile; "
                  "docs/RESULTS.md); on a CPU it only lengthens compiling"}
"""What an option does, for `--help`, where its name and default do not say it."""


class ConfigError(ValueError):
    """A bad option: the message is one sentence for a person."""


@dataclass(frozen=True)
class RunConfig:
    # what to run
    domain: str = "gridworld"
    map: str = "nine_rooms"           # gridworld map (nine_rooms: the paper's)
    domain_options: str = ""          # the domain factory's options: "observation=depth,width=64"
    method: str = "lsts"
    spec: str = ""                    # empty: the domain's default specification
    any_order: str = "lattice"        # any_order's graph: lattice (subset nodes) | expanded (the
                                      # plain `or` of every ordering; spec/__init__.py)
    trials: int = 10
    seed: int = 0
    budget: float = 5e7               # interactions per trial before a run gives up (paper)
    out: str = ""                     # run directory; empty: runs/<domain>-<method>-s<seed>
    # sub-task episodes
    reset_mode: str = "chain"         # chain (paper) | reached (DiRL) | teleport (authors' code)
    reached_buffer: int = REACHED_BUFFER  # reached: stored states per node (episodes.py)
    allocated: int = 0                # steps per sub-task; 0: the domain's (100, the paper's;
                                      # Panda: 50 control steps)
    horizon: int = 0                  # whole-task horizon of single-task methods; 0: the
                                      # larger of 500 and depth x allocated (methods.py)
    # teacher (defaults: the authors' code where the paper is silent)
    alpha: float = 0.1
    epsilon: float = 0.5
    window: int = 100                 # W: episodes in the convergence window
    eta: float = 0.93                 # success threshold of the convergence test
    eta_per_path: bool = False        # eta bounds a whole path: each edge needs eta^(1/depth)
    tau: float = -1.0                 # plateau |g_t - g_(t-1)| < tau; negative: off (code)
    signal: str = "return"            # return (paper) | progress (authors' code)
    sampler: str = "epsilon"          # epsilon-greedy | thompson
    eval_episodes: int = 200          # final evaluation of the chained policies from S0
    eval_every: int = 0               # teacher steps between whole-task curve points (0: off)
    eval_growth: float = 1.0          # > 1: curve points at steps growing by this factor (never
                                      # closer than eval_every): dense early, sparse late
    curve_episodes: int = 50          # episodes per curve point (counted apart, as evaluation)
    # baselines (BASELINES.md)
    potential: str = "distance"       # GSRS: distance (Camacho et al.) | value (VI ablation)
    kappa: float = 1.0                # GSRS distance potential scale
    gamma_rs: float = 0.9             # GSRS value-iteration discount
    edge_budget: float = 5e5          # DiRL: interactions per edge (DiRL^c: the cap)
    eval_segments: int = 100          # DiRL: rollouts estimating an edge's success
    edge_reward: str = "sparse"       # graph methods: sparse (LSTS) | dense (DiRL's quantitative)
    tscl_variant: str = "online"      # TSCL teacher: online | window | sampling
    tscl_selection: str = "epsilon"   # TSCL selection on |progress|: epsilon (0.1) | boltzmann
    tscl_policy: str = "shared"       # TSCL Student: shared (one edge-conditioned net, the
                                      # paper's) | per_edge (one policy per edge)
    qrm_is: bool = False              # QRM: truncated importance weight against the behaviour
    # student: ppo (every domain) | her (DDPG/SAC + hindsight replay, continuous domains; its
    # settings are HERConfig's defaults, student/her.py, but for num_envs, window and the her_
    # options below) | auto: her for continuous
    # domains (the paper's choice for Panda), else ppo
    student: str = "auto"
    her_algo: str = "ddpg"            # ddpg (the paper's) | sac
    # HER: gradient steps per cycle of num_envs x 50 steps (baselines' n_batches, 40 for its 38
    # parallel rollouts); more envs per trial (the GPU's cheap axis) want more of them
    her_batches: int = _HER.batches_per_cycle
    # HER: samples per gradient step and learner (baselines: 256 on each of 19 MPI workers,
    # whose gradients are averaged: 4864 a step)
    her_batch_size: int = _HER.batch_size
    # HER: gradient steps between target updates; 0: one per cycle (baselines'). With
    # num_envs k times baselines' and her_batches k times theirs, her_batches / k keeps the
    # targets' updates per interaction
    her_target_every: int = _HER.target_every
    # HER: actor and critic layer widths (baselines: 3 x 256)
    her_hidden: tuple = field(default=_HER.hidden)
    # HER: envs per trial that act without exploration noise while training, whose segments
    # alone then fill the convergence window (0: all explore and count, baselines')
    her_greedy_envs: int = _HER.greedy_envs
    # PPO: defaults are PPOConfig's (student/ppo.py says where each comes from)
    num_envs: int = _PPO.num_envs
    rollout_len: int = _PPO.rollout_len
    chunk_updates: int = _PPO.updates_per_chunk   # x = chunk_updates * rollout_len * num_envs
    epochs: int = _PPO.epochs
    minibatches: int = _PPO.minibatches
    lr: float = _PPO.lr
    gamma: float = _PPO.gamma
    gae_lambda: float = _PPO.gae_lambda
    clip: float = _PPO.clip
    vf_coef: float = _PPO.vf_coef
    ent_coef: float = _PPO.ent_coef
    max_grad_norm: float = _PPO.max_grad_norm
    advantage: str = _PPO.advantage
    torso: str = _PPO.torso
    hidden: tuple = field(default=_PPO.hidden)
    shared_torso: bool = _PPO.shared_torso   # one torso under actor and critic
    recurrent: int = _PPO.recurrent          # GRU size (0: feed-forward; student/networks.py)
    unroll: int = _PPO.unroll                # scan bodies per loop iteration (student/ppo.py)
    # bookkeeping
    checkpoint_every: int = 10        # teacher steps between checkpoints (0: never)
    # also a checkpoint once this many wall seconds have passed since the last (0: by steps
    # only): bounds what a cut-off run loses whatever its step time (paper_table's rows)
    checkpoint_seconds: float = 0.0
    shard: bool = True                # shard the trial axis over all devices when >1
    compact: bool = True              # drop finished trials from the running batch (halvings)
    progress: bool = True

    def validate(self) -> RunConfig:
        from .domain import domain_names
        from .methods import METHODS

        def bad(option, value, expected):
            raise ConfigError(f"--{option.replace('_', '-')}: {expected}, got {value!r}")

        if self.domain not in domain_names():
            bad("domain", self.domain, f"choose one of {', '.join(domain_names())}")
        if self.method not in METHODS:
            bad("method", self.method, f"choose one of {', '.join(sorted(METHODS))}")
        self.domain_kwargs()
        if self.learner == "her" and METHODS[self.method].make_student is not None:
            bad("student", self.student, f"method {self.method} needs the PPO student")
        if self.learner == "her" and self.edge_reward == "dense":
            bad("edge_reward", self.edge_reward,
                "the HER student learns from its own sparse reward: use --student ppo")
        if self.recurrent and self.learner == "her":
            bad("recurrent", self.recurrent, "the HER student has no recurrent policy: use "
                "--student ppo or --recurrent 0")
        if self.recurrent and self.method == "qrm":
            bad("recurrent", self.recurrent, "QRM relabels single steps for every head, which "
                "a recurrent policy's memory does not allow: use --recurrent 0")
        choices = {"student": ("auto", "ppo", "her"), "her_algo": ("ddpg", "sac"),
                   "reset_mode": RESET_MODES, "signal": ("return", "progress"),
                   "sampler": ("epsilon", "thompson"),
                   "advantage": ("gae", "mc"), "torso": ("mlp", "cnn"),
                   "potential": ("distance", "value"), "any_order": ANY_ORDER_FORMS,
                   "tscl_variant": ("online", "window", "sampling"),
                   "tscl_selection": ("epsilon", "boltzmann"), "tscl_policy": EDGE_POLICIES,
                   "edge_reward": EDGE_REWARDS}
        for name, options in choices.items():
            if getattr(self, name) not in options:
                bad(name, getattr(self, name), f"choose one of {', '.join(options)}")
        for name in ("trials", "num_envs", "rollout_len", "chunk_updates", "epochs",
                     "minibatches", "window", "eval_episodes", "unroll",
                     "eval_segments", "curve_episodes", "her_batches", "her_batch_size",
                     "reached_buffer"):
            if getattr(self, name) < 1:
                bad(name, getattr(self, name), "must be a positive integer")
        if self.her_target_every < 0 or (self.her_target_every
                                         and self.her_batches % self.her_target_every):
            bad("her_target_every", self.her_target_every,
                f"must be 0 (one target update per cycle) or divide --her-batches "
                f"({self.her_batches})")
        if not 0 <= self.her_greedy_envs < self.num_envs:
            bad("her_greedy_envs", self.her_greedy_envs,
                f"must be 0 or more and below --num-envs ({self.num_envs}): one env explores")
        for name in ("eval_every", "checkpoint_every", "allocated", "horizon", "recurrent"):
            if getattr(self, name) < 0:
                bad(name, getattr(self, name), "must be 0 or a positive integer")
        if self.checkpoint_seconds < 0:
            bad("checkpoint_seconds", self.checkpoint_seconds, "must be 0 (by steps only) or "
                "a positive number of seconds")
        for name in ("budget", "edge_budget", "kappa"):
            if getattr(self, name) <= 0:
                bad(name, getattr(self, name), "must be positive")
        for name in ("alpha", "epsilon", "eta", "gamma", "gae_lambda", "gamma_rs"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                bad(name, getattr(self, name), "must lie in [0, 1]")
        if self.eval_growth < 1.0:
            bad("eval_growth", self.eval_growth, "must be at least 1 (1: a fixed spacing)")
        if (self.num_envs * self.rollout_len) % self.minibatches:
            bad("minibatches", self.minibatches, "must divide num_envs * rollout_len")
        if self.recurrent and self.num_envs % self.minibatches:
            bad("minibatches", self.minibatches, "must divide num_envs with --recurrent (a "
                "minibatch holds whole env sequences)")
        for name in ("hidden", "her_hidden"):
            if not getattr(self, name) or any(int(h) < 1 for h in getattr(self, name)):
                bad(name, getattr(self, name), "must be positive layer widths like 64,64")
        return self

    def domain_kwargs(self) -> dict:
        """The domain factory's keyword arguments: `map` for the gridworld, then
        `domain_options` ("key=value,..." with YAML scalars), checked against the factory."""
        import yaml

        from .domain import domain_parameters
        if self.domain != "gridworld" and self.map != RunConfig.map:
            raise ConfigError(f"--map: only the gridworld domain takes a map (domain "
                              f"{self.domain!r} has its own), got {self.map!r}")
        kwargs = {"map": self.map} if self.domain == "gridworld" else {}
        for item in filter(None, (x.strip() for x in self.domain_options.split(","))):
            key, sep, value = item.partition("=")
            if not sep:
                raise ConfigError(f"--domain-options: expected key=value, got {item!r}")
            kwargs[key.strip()] = yaml.safe_load(value)
        accepted = domain_parameters(self.domain)
        unknown = sorted(set(kwargs) - set(accepted))
        if unknown:
            raise ConfigError(f"--domain-options: domain {self.domain!r} has no option "
                              f"{unknown[0]!r} (it takes: {', '.join(accepted) or 'none'})")
        return kwargs

    @property
    def out_dir(self) -> str:
        return self.out or os.path.join("runs", f"{self.domain}-{self.method}-s{self.seed}")

    @property
    def chunk_interactions(self) -> int:
        if self.learner == "her":
            return self.her().chunk_interactions
        return self.chunk_updates * self.rollout_len * self.num_envs

    @property
    def learner(self) -> str:
        """The Student this run uses: `student`, with auto resolved by the domain's actions."""
        if self.student != "auto":
            return self.student
        from .domain import is_continuous
        return "her" if is_continuous(self.domain) else "ppo"

    def her(self) -> HERConfig:
        return HERConfig(algo=self.her_algo, num_envs=self.num_envs, window=self.window,
                         batches_per_cycle=self.her_batches, batch_size=self.her_batch_size,
                         target_every=self.her_target_every, greedy_envs=self.her_greedy_envs,
                         hidden=tuple(int(h) for h in self.her_hidden))

    def ppo(self) -> PPOConfig:
        same = ({f.name for f in fields(PPOConfig)}
                & {f.name for f in fields(RunConfig)}) - {"hidden"}
        return PPOConfig(**{name: getattr(self, name) for name in same},
                         updates_per_chunk=self.chunk_updates,
                         hidden=tuple(int(h) for h in self.hidden))

    def to_dict(self) -> dict:
        """The settings as config.json records them, and `--resume` reads them back. `map`
        only for the gridworld: the other domains have one building each, and a search and
        rescue run's file saying `map: nine_rooms` (the field's default) would mislead."""
        d = dataclasses.asdict(self)
        d["hidden"], d["her_hidden"] = list(self.hidden), list(self.her_hidden)
        if self.domain != "gridworld":
            del d["map"]
        # reached mode's ring only where it is stored or was set: runs recorded before the
        # option existed then match (and resume) as they ran
        if self.reset_mode != "reached" and self.reached_buffer == REACHED_BUFFER:
            del d["reached_buffer"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        """The configuration that `to_dict` recorded as `d` (what `--resume` rebuilds). A
        reached-mode record without `reached_buffer` ran before the option, with 64."""
        if d.get("reset_mode") == "reached":
            d = {"reached_buffer": 64, **d}
        return cls(**{**d, "hidden": tuple(d["hidden"]),
                      "her_hidden": tuple(d.get("her_hidden", HERConfig.hidden))})

    @classmethod
    def of_run(cls, run_dir: str) -> RunConfig:
        """The configuration a run folder's config.json recorded, writing to that folder
        again (what `--resume` continues and benchmarks/same_policies.py rebuilds)."""
        saved = os.path.join(run_dir, "config.json")
        try:
            stored = json.load(open(saved))["config"]
        except (OSError, ValueError, KeyError):
            raise ConfigError(f"{saved} is missing or unreadable") from None
        return cls.from_dict({**stored, "out": run_dir}).validate()


_TYPES = get_type_hints(RunConfig)


def _convert(name: str, value):
    kind = _TYPES[name]
    try:
        if kind is bool:
            if isinstance(value, bool):
                return value
            if str(value).lower() in ("1", "true", "yes", "on"):
                return True
            if str(value).lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if kind is tuple:
            items = value if isinstance(value, (list, tuple)) else str(value).split(",")
            return tuple(int(v) for v in items)
        if kind is int:
            f = float(value)
            if f != int(f):
                raise ValueError
            return int(f)
        return kind(value)
    except (TypeError, ValueError):
        raise ConfigError(f"--{name.replace('_', '-')}: expected {kind.__name__}, "
                          f"got {value!r}") from None


def load_file(path: str) -> dict:
    try:
        text = open(path).read()
    except OSError as err:
        raise ConfigError(f"--config: cannot read {path}: {err.strerror}") from None
    try:
        if path.endswith((".yaml", ".yml")):
            import yaml
            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except Exception as err:  # noqa: BLE001 - any parse error is the file's fault
        raise ConfigError(f"--config: {path} is not valid "
                          f"{'YAML' if path.endswith(('.yaml', '.yml')) else 'JSON'}: "
                          f"{str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--config: {path} must hold a mapping of option: value")
    known = {f.name for f in fields(RunConfig)}
    for key in data:
        norm = str(key).replace("-", "_")
        if norm not in known:
            raise ConfigError(f"--config: unknown option {key!r} in {path}")
    return {str(k).replace("-", "_"): v for k, v in data.items()}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ConfigError(message)


def build_parser(prog: str) -> argparse.ArgumentParser:
    ap = _Parser(prog=prog, description="Train LSTS or a baseline on a domain.",
                 argument_default=argparse.SUPPRESS)
    ap.add_argument("--preset", help="named options under which a domain's task was learnt "
                    f"({', '.join(PRESETS)}; lsts_jax/presets.py); --config and flags "
                    "override them")
    ap.add_argument("--config", help="YAML or JSON file of options (flags override it)")
    ap.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its checkpoint")
    for f in fields(RunConfig):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        about = f"{HELP[f.name]}; " if f.name in HELP else ""
        ap.add_argument("--" + f.name.replace("_", "-"), dest=f.name, metavar=f.name.upper(),
                        help=f"{about}default: {default}")
    return ap


def parse_config(argv, prog: str = "python -m lsts_jax.run") -> tuple[RunConfig, str | None]:
    """(config, resume dir or None) from command-line arguments."""
    args = vars(build_parser(prog).parse_args(argv))
    resume = args.pop("resume", None)
    try:
        values = preset(args.pop("preset")) if "preset" in args else {}
    except ValueError as err:
        raise ConfigError(str(err)) from None
    values.update(load_file(args.pop("config")) if "config" in args else {})
    values.update(args)
    conf = RunConfig(**{k: _convert(k, v) for k, v in values.items()})
    return conf.validate(), resume

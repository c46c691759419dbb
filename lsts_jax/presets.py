"""Named sets of run options (`--preset NAME`): the settings under which a domain's task was
learnt, where the domain's own defaults (the paper's spec, the learners' published defaults)
learn little or nothing in a budget one would try.

A preset sits under everything else: `--config` files and flags override any of its options,
and the run's config.json records the options that ran, not the preset's name. benchmarks/
tables that run a preset's rows take their options from here, so a table and the one-line
command run the same thing.
"""

from __future__ import annotations

PRESETS = {
    # docs/PANDA.md, "bench_panda's LSTS row: five trials in reached mode" (session 44, one
    # H100): LSTS learnt the whole task in 5 of 5 trials at (2.00 +- 0.29)e6 interactions,
    # whole-task success 0.671. The helper spec (reach behind a cube, then push it), the
    # domain's defaults written out (the push start, the gripper blocked closed, the pushing
    # spots), 64 envs a trial with 320 batches of 256 a cycle and targets every 40 gradient
    # steps, 8 greedy envs filling the convergence window, DiRL's episode starts (`reached`;
    # the chain finished no trial by 4e6), DiRL^c's edge cap 2e6. With the paper's spec and
    # HER's defaults no edge was learnt in 1e6 interactions.
    "panda": {
        "domain": "panda",
        "spec": "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2",
        "domain_options": "start=push,gripper=closed,spots=true",
        "num_envs": 64, "her_batches": 320, "her_batch_size": 256, "her_target_every": 40,
        "her_greedy_envs": 8, "eval_episodes": 64, "reset_mode": "reached",
        "budget": 4e6, "edge_budget": 2e6,
    },
}


def preset(name: str) -> dict:
    """The options of preset `name`; ValueError naming the presets there are otherwise."""
    if name not in PRESETS:
        raise ValueError(f"--preset: unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return dict(PRESETS[name])


def as_flags(options: dict) -> tuple[str, ...]:
    """`options` as command-line flags (`--num-envs 64 ...`), for tools that build a run's
    command line (benchmarks/paper_table.py's rows)."""
    return tuple(part for key, value in options.items()
                 for part in ("--" + key.replace("_", "-"), str(value)))

"""What the benchmarks of the scripted Panda pusher share (panda_gripper: another gripper
command; panda_noise_ceiling: DDPG's exploration around each action): a row of episodes in
C MuJoCo physics, one per layout, each under its own perturbation of the pusher's actions,
and the JSON file plus printed table of such rows."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lsts_jax import runio

RESULTS = Path(__file__).resolve().parent / "results"


def parser(doc: str, benchmark: str, steps: int, per: str) -> argparse.ArgumentParser:
    """The options every such benchmark takes: --layouts (per `per`), --steps (default
    `steps`), --seed and --out (default results/<benchmark>_<device>.json)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--layouts", type=int, default=64, help=f"reset layouts per {per}")
    ap.add_argument("--steps", type=int, default=steps, help="control steps per episode")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path,
                    help=f"JSON path (default results/{benchmark}_<device>.json)")
    return ap


def parse(ap: argparse.ArgumentParser, argv) -> argparse.Namespace:
    """`ap`'s arguments, refused in one sentence unless --layouts and --steps are positive."""
    args = ap.parse_args(argv)
    if args.layouts < 1 or args.steps < 1:
        ap.error("--layouts and --steps must be positive")
    return args


def push_row(env, keys, steps: int, perturbs) -> dict:
    """In how many of the layouts `keys` cube 1 reached its goal within `steps` control steps,
    the median step of those, and each layout's step (None: not reached); layout i's actions
    pass through ``perturbs[i]`` (envs/panda/cphysics.py's `scripted_push`)."""
    from lsts_jax.envs.panda.cphysics import scripted_push

    reached = [scripted_push(env, key, steps, perturb) for key, perturb in zip(keys, perturbs)]
    done = [t for t in reached if t is not None]
    return {"reached": len(done), "layouts": len(reached),
            "median_step": float(np.median(done)) if done else None, "steps": reached}


def write(benchmark: str, config: dict, rows: list[dict], out: Path | None, **extra) -> Path:
    """Writes rows (and `extra` entries) with config and provenance to `out` (default
    results/<benchmark>_<device>.json); returns the path."""
    out = out or RESULTS / f"{benchmark}_{runio.device_tag()}.json"
    runio.write_json(str(out), {"benchmark": benchmark, "created": runio.utc_now(),
                                "config": config, **runio.provenance(), "rows": rows, **extra})
    return out


def report(benchmark: str, title: str, config: dict, rows: list[dict], header: str,
           labels: list[str], out: Path | None) -> Path:
    """Writes rows with config and provenance (`write`) and prints them under `title`, one
    per label."""
    out = write(benchmark, config, rows, out)
    width = max(len(header), *map(len, labels))
    print(title)
    print(f"{header:>{width}} {'reached':>9} {'median step':>12}")
    for label, r in zip(labels, rows):
        med = "-" if r["median_step"] is None else f"{r['median_step']:.0f}"
        print(f"{label:>{width}} {r['reached']:>4}/{r['layouts']:<4} {med:>12}")
    print(f"wrote {out}")
    return out

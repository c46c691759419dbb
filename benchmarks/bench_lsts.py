"""LSTS and LSTS^ct on NineRooms: interactions to a converged policy list, final success, paths.

Settings: the paper's (chain mode: episodes start at S0 and walk the learned prefix; allocated
100) and the authors' code's (teleport: hand-placed starts per node). 10 trials each as one
trial-vmapped program. Prints a table, writes benchmarks/results/lsts_<device>.json (config,
versions, device, seeds, per-trial summaries). The paper's Table 1: LSTS (2.72 +- 0.31)e6 at
success 0.96; LSTS^ct (2.45 +- 0.25)e6.

    python benchmarks/bench_lsts.py [--trials 10] [--budget 5e6] [--settings chain,teleport]
    python benchmarks/bench_lsts.py --name ent1e-3 --ent-coef 1e-3   # any run option, named

Options this script does not know go to every run as `python -m lsts_jax.run` options; with
`--name N` the JSON is lsts_<device>_N.json.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import Counter

from lsts_jax import runio
from lsts_jax.config import parse_config
from lsts_jax.trainer import run

PAPER = {"lsts": (2.72e6, 0.31e6, 0.96), "lsts_ct": (2.45e6, 0.25e6, None)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--budget", type=float, default=5e6)
    ap.add_argument("--settings", default="chain,teleport")
    ap.add_argument("--methods", default="lsts,lsts_ct")
    ap.add_argument("--name", default="", help="suffix of the JSON file")
    args, run_options = ap.parse_known_args()
    rows = []
    for setting in args.settings.split(","):
        for method in args.methods.split(","):
            with tempfile.TemporaryDirectory() as out:
                cfg, _ = parse_config([
                    "--domain", "gridworld", "--method", method, "--trials", str(args.trials),
                    "--seed", "0", "--budget", str(args.budget), "--out", out,
                    "--reset-mode", setting, "--progress", "false", "--checkpoint-every", "0",
                    *run_options])
                t0 = time.perf_counter()
                s = run(cfg)
                wall = time.perf_counter() - t0
            per_edge: dict[str, list[float]] = {}
            for t in s["trials"]:
                for name, rate in t["eval_policy_success"].items():
                    per_edge.setdefault(name, []).append(rate)
            paths = Counter(" ".join(f"{a}->{b}" for a, b in t["path"]) for t in s["trials"])
            row = {"method": method, "setting": setting, "trials": args.trials,
                   "interactions_mean": s["interactions_mean"],
                   "interactions_sd": s["interactions_sd"],
                   "final_success_mean": s["final_success_mean"],
                   "final_success_sd": s["final_success_sd"],
                   "converged": sum(t["converged"] for t in s["trials"]),
                   "paths": dict(paths), "wall_s": round(wall, 1), "settings": s["settings"],
                   "eval_edge_success_mean": {k: sum(v) / len(v) for k, v in per_edge.items()},
                   "per_trial": s["trials"], "paper": PAPER.get(method)}
            rows.append(row)
            print(f"{method:8s} {setting:9s} {row['interactions_mean']:.3g} +- "
                  f"{row['interactions_sd']:.2g}  success {row['final_success_mean']:.3f} +- "
                  f"{row['final_success_sd']:.3f}  {row['converged']}/{args.trials} converged "
                  f"{wall:.0f} s  eval per edge " + " ".join(
                      f"{k}:{v:.3f}" for k, v in row["eval_edge_success_mean"].items()),
                  flush=True)
    print("\n| method | setting | interactions | final success | converged | paths | wall s |")
    print("|---|---|---:|---:|---:|---|---:|")
    for r in rows:
        print(f"| {r['method']} | {r['setting']} | ({r['interactions_mean'] / 1e6:.2f} +- "
              f"{r['interactions_sd'] / 1e6:.2f})e6 | {r['final_success_mean']:.3f} +- "
              f"{r['final_success_sd']:.3f} | {r['converged']}/{r['trials']} | "
              f"{'; '.join(f'{p} x{n}' for p, n in r['paths'].items())} | {r['wall_s']} |")
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                       f"lsts_{runio.device_tag()}{'_' + args.name if args.name else ''}.json")
    runio.write_json(out, {"benchmark": "lsts_nine_rooms",
                           "config": {**vars(args), "run_options": run_options},
                           **runio.provenance(), "rows": rows})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

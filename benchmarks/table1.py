"""Table 1 of the paper, regenerated: every method x trials on NineRooms, one shared Student.

For each method a run (`lsts_jax.trainer.run`) with whole-task curve points every `--eval-every`
teacher steps; then a table of interactions to a converged policy set (mean +- sd; methods that
never converge report the budget they spent) and final whole-task success (mean +- sd) with the
paper's numbers beside ours, a learning-curve figure (whole-task success from S0 against
training interactions, mean and a one-sd band over trials), time-to-threshold at 95 % success
(LSTS against the best baseline, LSTS^ct against LSTS) and unpaired t-tests (scipy, Welch) of
success at 1e7 interactions (or at the budget, if smaller) between LSTS and each other method.

    python benchmarks/table1.py            # GPU scale: 10 trials, budget 5e7
    python benchmarks/table1.py --small    # this CPU: 3 trials, budget 5e5, <= 30 min

Writes benchmarks/results/table1_<device>[_small].{json,md} and the figure beside them. Any
further option goes to every run (as `python -m lsts_jax.run` options).

Each method's row, per-trial curve and provenance also go to <out>/<method>/table1_row.json.
With `--reuse`, a method whose row file was made with the same trials, budget, edge budget and
run options is read back instead of run again: the table can be gathered over several calls
(the GPU machine's calls last at most 10 minutes), here or on another machine; the device in
the file names and provenance is then the rows' (all must agree), not this process's.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from scipy import stats

from lsts_jax import runio
from lsts_jax.config import parse_config
from lsts_jax.trainer import run

METHODS = ("lsts", "lsts_ct", "dirl_c", "dirl", "qrm", "gsrs", "tscl", "lfs")
# The paper's Table 1 (interactions mean, sd; success mean); None where it gives none.
PAPER = {"lsts": (2.72e6, 0.31e6, 0.96), "lsts_ct": (2.45e6, 0.25e6, None),
         "dirl_c": (4.06e6, 0.37e6, None), "dirl": (5.47e6, 0.40e6, None),
         "qrm": (None, None, "0-0.05 at 5e7"), "gsrs": (None, None, "0-0.05 at 5e7"),
         "tscl": (None, None, "0-0.05 at 5e7"), "lfs": (None, None, "0-0.05 at 5e7")}
THRESHOLD, T_TEST_AT = 0.95, 1e7


def curve_on_grid(npz, grid, final_success, converged_at):
    """Per-trial whole-task success at the interactions in `grid`: the last curve point at or
    before each x; after a trial stops, its final evaluation."""
    xs, ys = npz["eval_interactions"], npz["eval_success"]        # [n_points, trials]
    out = np.zeros((xs.shape[1], len(grid)))
    for i in range(xs.shape[1]):
        idx = np.searchsorted(xs[:, i], grid, side="right") - 1
        out[i] = np.where(idx >= 0, ys[np.maximum(idx, 0), i], 0.0)
        out[i, grid >= converged_at[i]] = final_success[i]
    return out


def first_crossing(grid, mean_curve):
    hit = np.flatnonzero(mean_curve >= THRESHOLD)
    return float(grid[hit[0]]) if len(hit) else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--small", action="store_true", help="CPU size: 3 trials, budget 5e5")
    ap.add_argument("--trials", type=int)
    ap.add_argument("--budget", type=float)
    ap.add_argument("--edge-budget", type=float, help="DiRL's per-edge budget")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--out", default="runs/table1")
    ap.add_argument("--reuse", action="store_true",
                    help="read back methods already run with the same settings under --out")
    args, run_options = ap.parse_known_args()
    trials = args.trials or (3 if args.small else 10)
    budget = args.budget or (5e5 if args.small else 5e7)
    edge_budget = args.edge_budget or (1e5 if args.small else 5e5)
    methods = args.methods.split(",")
    rows, curves = [], {}
    grid = np.linspace(0, budget, 201)
    key = {"trials": trials, "budget": budget, "edge_budget": edge_budget,
           "run_options": run_options}
    origin = {}
    for method in methods:
        out = os.path.join(args.out, method)
        saved = _saved_row(os.path.join(out, "table1_row.json"), key) if args.reuse else None
        if saved is None:
            saved = _run_method(method, out, key, grid)
        rows.append(saved["row"])
        curves[method] = np.asarray(saved["curve"])
        origin[method] = saved["provenance"]
        r = saved["row"]
        print(f"{method:8s} ({r['interactions_mean']:.3g} +- {r['interactions_sd']:.2g}) success "
              f"{r['final_success_mean']:.3f} +- {r['final_success_sd']:.3f}  "
              f"{r['converged']}/{trials} converged  {r['wall_s']:.0f} s", flush=True)
    devices = {runio.device_tag(p["device"]) for p in origin.values()}
    if len(devices) > 1:
        raise SystemExit(f"table1: the rows under {args.out} come from different devices "
                         f"({', '.join(sorted(devices))}); rerun them on one")
    provenance = next(iter(origin.values()))

    mean = {m: c.mean(0) for m, c in curves.items()}
    cross = {m: first_crossing(grid, mean[m]) for m in methods}
    baselines = [m for m in methods if m not in ("lsts", "lsts_ct")]
    reached = [m for m in baselines if cross[m] is not None]
    best = min(reached, key=lambda m: cross[m]) if reached else None
    ttt = {}
    if "lsts" in cross and best and cross["lsts"] is not None:
        ttt["lsts_vs_" + best] = cross[best] - cross["lsts"]
    if "lsts" in cross and "lsts_ct" in cross and None not in (cross["lsts"], cross["lsts_ct"]):
        ttt["lsts_ct_vs_lsts"] = cross["lsts"] - cross["lsts_ct"]
    at = int(np.searchsorted(grid, min(T_TEST_AT, budget), side="right") - 1)
    tests = {}
    if "lsts" in curves:
        for m in methods:
            if m != "lsts":
                r = stats.ttest_ind(curves["lsts"][:, at], curves[m][:, at], equal_var=False)
                tests[m] = {"t": float(np.nan_to_num(r.statistic)),
                            "p": float(np.nan_to_num(r.pvalue, nan=1.0))}

    tag = runio.device_tag(provenance["device"]) + ("_small" if args.small else "")
    base = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", f"table1_{tag}")
    figure = base + ".png"
    _plot(grid, curves, figure)
    md = _markdown(rows, cross, ttt, tests, grid[at], figure)
    runio.write_bytes(base + ".md", md.encode())
    runio.write_json(base + ".json", {
        "benchmark": "table1_nine_rooms", "config": {**vars(args), **key},
        **provenance, "total_wall_s": round(sum(r["wall_s"] for r in rows), 1), "rows": rows, "time_to_threshold_95": ttt,
        "first_crossing_95": cross, "t_tests_at": float(grid[at]), "t_tests": tests,
        "curve_grid": grid.tolist(), "mean_curves": {m: v.tolist() for m, v in mean.items()}})
    print(md)
    print(f"wrote {base}.json, .md, .png")


def _run_method(method, out, key, grid):
    """One method's run: its table row, per-trial curve on `grid`, provenance; saved in `out`."""
    cfg, _ = parse_config(["--domain", "gridworld", "--method", method, "--trials",
                           str(key["trials"]), "--seed", "0", "--budget", str(key["budget"]),
                           "--out", out, "--progress", "false", "--checkpoint-every", "0",
                           "--eval-every", "10", "--edge-budget", str(key["edge_budget"]),
                           *key["run_options"]])
    t0 = time.perf_counter()
    s = run(cfg)
    wall = time.perf_counter() - t0
    inter = np.array([t["interactions"] for t in s["trials"]], float)
    final = np.array([t["final_success"] for t in s["trials"]])
    stopped = np.where([t["converged"] for t in s["trials"]], inter, np.inf)
    curve = curve_on_grid(np.load(os.path.join(out, "curves.npz")), grid, final, stopped)
    row = {"method": method, "trials": key["trials"],
           "converged": int(sum(t["converged"] for t in s["trials"])),
           "interactions_mean": float(inter.mean()), "interactions_sd": float(inter.std()),
           "final_success_mean": float(final.mean()), "final_success_sd": float(final.std()),
           "wall_s": round(wall, 1), "paper": PAPER.get(method), "settings": s["settings"]}
    saved = {"key": key, "row": row, "curve": curve.tolist(), "provenance": runio.provenance()}
    runio.write_json(os.path.join(out, "table1_row.json"), saved)
    return saved


def _saved_row(path, key):
    """The saved row at `path` if it was made with `key`'s settings, else None."""
    if not os.path.exists(path):
        return None
    with open(path) as f:
        saved = json.load(f)
    return saved if saved.get("key") == key else None


def _markdown(rows, cross, ttt, tests, at, figure):
    def sci(m, sd):
        return f"({m / 1e6:.2f} +- {sd / 1e6:.2f})e6"

    lines = ["| method | interactions | success | converged | paper interactions | paper "
             "success | crosses 95 % at |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        p_int, p_sd, p_succ = r["paper"] or (None, None, None)
        c = cross[r["method"]]
        lines.append(f"| {r['method']} | {sci(r['interactions_mean'], r['interactions_sd'])} | "
                     f"{r['final_success_mean']:.3f} +- {r['final_success_sd']:.3f} | "
                     f"{r['converged']}/{r['trials']} | "
                     f"{sci(p_int, p_sd) if p_int else 'did not converge'} | "
                     f"{p_succ if p_succ is not None else '-'} | "
                     f"{f'{c:.3g}' if c is not None else 'never'} |")
    lines += ["", "Time to threshold (95 % whole-task success, mean curves): "
              + (", ".join(f"{k}: {v:.3g}" for k, v in ttt.items()) or "not reached"),
              "", f"Welch t-tests of success at {at:.3g} interactions, LSTS against:", "",
              "| method | t | p |", "|---|---:|---:|"]
    lines += [f"| {m} | {v['t']:.2f} | {v['p']:.3g} |" for m, v in tests.items()]
    lines += ["", f"Curves: {os.path.basename(figure)}", ""]
    return "\n".join(lines)


def _plot(grid, curves, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lsts_jax.spec.graph import atomic_savefig
    fig, ax = plt.subplots(figsize=(7, 4))
    for m, c in curves.items():
        mu, sd = c.mean(0), c.std(0)
        ax.plot(grid, mu, label=m)
        ax.fill_between(grid, np.clip(mu - sd, 0, 1), np.clip(mu + sd, 0, 1), alpha=0.15)
    ax.axhline(THRESHOLD, ls=":", color="0.5")
    ax.set_xscale("log")      # converging methods finish two orders of magnitude before the budget
    ax.set_xlim(grid[1], grid[-1])
    ax.set_xlabel("training interactions (log scale)")
    ax.set_ylabel("whole-task success from S0")
    ax.set_title("NineRooms: mean and one sd over trials")
    ax.legend(fontsize=7)
    atomic_savefig(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    main()

"""Rows of one results table run more than once (other seeds, other calls) pooled into one
comparison: more trials per row than one run gave, without rerunning the first.

    python -m benchmarks.pool_rows --name bench_planar_push_cpu_direct_or_helped_2x256_pooled \
        benchmarks/results/bench_planar_push_cpu_direct_or_helped_2x256_runs \
        benchmarks/results/bench_planar_push_cpu_direct_or_helped_2x256_seed1_runs

Each source is a table's `--out` folder (paper_table.py): <row>/table_row.json and
<row>/summary.json per row. The sources must be the same experiment: the same domain, budget,
edge budget and run options (less `--seed` and the trial count), on one platform (rows of
several cards are named by all of them, gpu-h100-h200; each source's provenance says which), and no
trial seed may come twice (two runs at one seed are one sample counted twice: refused). Per
row: trials, converged count, interactions to a converged policy set and final whole-task
success (mean +- sd over every trial), where the pooled mean curve first crosses the
threshold; Welch t-tests of interactions and of final success between the reference row
(LSTS when there is one) and each other row. Writes benchmarks/results/<name>.{json,md,png}.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from benchmarks.paper_table import RESULTS, _plot, first_crossing, sci, welch, without_options
from lsts_jax import runio


def _load(source, name):
    """Row `name` of `source`: its table_row.json (key, row, curve, provenance) and the trials
    of its summary.json."""
    folder = os.path.join(source, name)
    try:
        with open(os.path.join(folder, "table_row.json")) as f:
            saved = json.load(f)
        with open(os.path.join(folder, "summary.json")) as f:
            saved["trials"] = json.load(f)["trials"]
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"{folder}: not a table row with its summary ({e})") from None
    return saved


def _experiment(saved):
    """What two sources of one row must share: the table key less trials and seed."""
    key = {k: v for k, v in saved["key"].items() if k != "trials"}
    return {**key, "run_options": without_options(key.get("run_options", []), ("--seed",))}


def pool(sources, names):
    """Each row of `names` over every source: {row: {"trials": [...], "curve": array,
    "sources": [...]}}, after checking that the sources are one experiment on one platform,
    and the device name for its files."""
    pooled, devices = {}, []
    for name in names:
        loaded = [(s, _load(s, name)) for s in sources]
        first = _experiment(loaded[0][1])
        seeds = []
        for source, saved in loaded:
            if _experiment(saved) != first:
                raise SystemExit(f"row {name}: {source} ran other settings than {sources[0]} "
                                 f"({_experiment(saved)} against {first}); pool one experiment")
            devices += runio.recorded_devices(saved["provenance"])
            seeds += [t["seed"] for t in saved["trials"]]
        repeated = sorted({s for s in seeds if seeds.count(s) > 1})
        if repeated:
            raise SystemExit(f"row {name}: trial seed {repeated[0]} comes in more than one "
                             "source; a repeated seed is one sample counted twice")
        pooled[name] = {
            "trials": [t for _, saved in loaded for t in saved["trials"]],
            "curve": np.concatenate([np.asarray(saved["curve"]) for _, saved in loaded]),
            "sources": [{"source": s, "trials": len(saved["trials"]),
                         "seeds": [t["seed"] for t in saved["trials"]],
                         "provenance": saved["provenance"]} for s, saved in loaded],
            "key": first}
    try:
        return pooled, runio.devices_tag(devices)
    except ValueError as e:
        raise SystemExit(f"the sources' rows come from different platforms ({e}); "
                         "pool rows of one") from None


def _row(name, p):
    inter = np.array([t["interactions"] for t in p["trials"]], float)
    final = np.array([t["final_success"] for t in p["trials"]], float)
    return {"method": name, "trials": len(inter),
            "converged": int(sum(t["converged"] for t in p["trials"])),
            "interactions": inter.tolist(), "final_success": final.tolist(),
            "interactions_mean": float(inter.mean()), "interactions_sd": float(inter.std()),
            "final_success_mean": float(final.mean()), "final_success_sd": float(final.std())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", help="a table's --out folders, one per run")
    ap.add_argument("--name", required=True, help="file stem under benchmarks/results/")
    ap.add_argument("--rows", help="rows to pool (default: those of the first source)")
    ap.add_argument("--threshold", type=float, default=0.5,
                    help="whole-task success of the first-crossing figures (default 0.5)")
    args = ap.parse_args(argv)
    if len(args.sources) < 2:
        ap.error("pool needs two sources or more")
    if not 0 < args.threshold <= 1:
        ap.error(f"--threshold is a success rate in (0, 1], got {args.threshold:g}")
    if not args.name or os.sep in args.name:
        ap.error(f"--name is a file stem (no folders), got {args.name!r}")
    for s in args.sources:
        if not os.path.isdir(s):
            ap.error(f"no folder {s}")
    names = (args.rows.split(",") if args.rows else
             sorted(n for n in os.listdir(args.sources[0])
                    if os.path.exists(os.path.join(args.sources[0], n, "table_row.json"))))
    if not names:
        ap.error(f"{args.sources[0]} holds no table rows")
    pooled, device = pool(args.sources, names)
    budget = pooled[names[0]]["key"]["budget"]
    grid = np.linspace(0, budget, pooled[names[0]]["curve"].shape[1])
    rows = {n: _row(n, p) for n, p in pooled.items()}
    cross = {n: first_crossing(grid, p["curve"].mean(0), args.threshold)
             for n, p in pooled.items()}
    ref = "lsts" if "lsts" in rows else names[0]
    tests = {n: {"interactions": welch(rows[ref]["interactions"], rows[n]["interactions"]),
                 "final_success": welch(rows[ref]["final_success"], rows[n]["final_success"])}
             for n in names if n != ref}

    base = os.path.join(RESULTS, args.name)
    os.makedirs(RESULTS, exist_ok=True)
    _plot(grid, {n: p["curve"] for n, p in pooled.items()}, base + ".png",
          f"{args.name} (pooled)", [args.threshold])
    md = _markdown(rows, cross, tests, ref, args)
    runio.write_bytes(base + ".md", md.encode())
    runio.write_json(base + ".json", {
        "benchmark": "pool_rows", "created": runio.utc_now(), "device": device,
        "config": vars(args), "experiment": pooled[names[0]]["key"],
        "sources": {n: p["sources"] for n, p in pooled.items()}, "rows": list(rows.values()),
        "threshold": args.threshold, "first_crossing": cross, "reference": ref,
        "t_tests": tests, "curve_grid": grid.tolist(),
        "mean_curves": {n: p["curve"].mean(0).tolist() for n, p in pooled.items()},
        "pooled_by": runio.provenance()})
    print(md)
    print(f"wrote {base}.json, .md, .png")


def _markdown(rows, cross, tests, ref, args):
    lines = [f"Pooled over {len(args.sources)} runs: {', '.join(args.sources)}", "",
             f"| row | trials | interactions | success | converged | crosses "
             f"{args.threshold:.0%} at |", "|---|---:|---:|---:|---:|---:|"]
    for n, r in rows.items():
        c = cross[n]
        inter = sci(r["interactions_mean"], r["interactions_sd"])
        lines.append(f"| {n} | {r['trials']} | {inter} | {r['final_success_mean']:.3f} +- "
                     f"{r['final_success_sd']:.3f} | {r['converged']}/{r['trials']} | "
                     f"{f'{c:.3g}' if c is not None else 'never'} |")
    lines += ["", f"Welch t-tests, {ref} against:", "",
              "| row | interactions t | p | final success t | p |", "|---|---:|---:|---:|---:|"]
    lines += [f"| {n} | {v['interactions']['t']:.2f} | {v['interactions']['p']:.3g} | "
              f"{v['final_success']['t']:.2f} | {v['final_success']['p']:.3g} |"
              for n, v in tests.items()]
    return "\n".join(lines + ["", f"Curves: {args.name}.png", ""])


if __name__ == "__main__":
    main()

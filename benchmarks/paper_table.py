"""A results table of the paper regenerated: rows (a method, possibly with extra run options)
x trials on one domain, all on the shared Student (Table 1: NineRooms; Table 2: search and
rescue).

For each row a run (`lsts_jax.trainer.run`) with whole-task curve points every 10 teacher
steps; then a table of interactions to a converged policy set (mean +- sd; rows that never
converge report the budget they spent), final whole-task success (mean +- sd) and the number of
sub-tasks (graph edges), with the paper's numbers beside ours; a learning-curve figure
(whole-task success from S0 against training interactions, mean and a one-sd band over trials);
time-to-threshold at the table's success threshold, 95 % by default (LSTS against the best
baseline, LSTS^ct against LSTS), each row's first crossing of further levels (`--also-at`:
where the threshold may be out of every row's reach) and unpaired t-tests (scipy, Welch) of
success at 1e7 interactions (or at the budget, if smaller) between LSTS and each other row.

Each row's table entry, per-trial curve and provenance also go to <out>/<row>/table_row.json.
With `--reuse`, a row whose file was made with the same domain, trials, budget, edge budget (for
DiRL and DiRL^c only, the methods it changes) and run options is read back instead of run
again: a table can be gathered over several calls (the GPU machine's calls last at most 10
minutes), here or on another machine, and DiRL^c rerun at another cap beside the other rows;
the device in the file names and provenance is then the rows', not this process's: every card
they trained on (gpu-h100-h200 where some ran on H100s and some on H200s, or one was resumed
on the other; the markdown then names each row's cards). Rows of different platforms (CPU and
GPU) are refused. Options that only lay the program out for the device (`--unroll`:
tests/test_student.py shows it changes no number) go to every run but not into that
comparison, so rows run with and without them gather into one table; each row's settings
still record them. A table's `setting` (Table 2's map and teacher step) is run options of the
full-size table, before the command line's and compared as those are.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

from lsts_jax import runio
from lsts_jax.config import RunConfig, parse_config
from lsts_jax.methods import METHODS
from lsts_jax.trainer import run

T_TEST_AT = 1e7
# A row's checkpoints (what --reuse resumes): every CHECKPOINT_SECONDS of wall time, so that a
# GPU call cut off at its limit keeps every row's progress to within a minute or so, also a
# row that converges in few steps (session 37's LSTS^ct, checkpointed then every 100 steps,
# lost a whole call) or one whose steps are slow; and every CHECKPOINT_EVERY teacher steps.
# Ten search-and-rescue trials take 0.6-0.8 s a checkpoint on a 2-core CPU, so every 100 steps
# of about 37 ms (Table 1's on an H100) would have cost about a sixth of the row's time.
CHECKPOINT_SECONDS = 30
CHECKPOINT_EVERY = 1000
# the eight methods of the paper's comparison, each a row of its own in both tables
PAPER_METHODS = ("lsts", "lsts_ct", "dirl_c", "dirl", "qrm", "gsrs", "tscl", "lfs")
PLAIN_ROWS = {m: (m, ()) for m in PAPER_METHODS}
RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
LAYOUT_OPTIONS = ("--unroll",)   # run options (each with one value) that change no number


@dataclass(frozen=True)
class Table:
    name: str                 # file stem: benchmarks/results/<name>_<device>[_small].*
    domain: str
    rows: dict                # row name -> (method, extra run options)
    paper: dict               # row name -> (interactions mean, sd, success); None entries unknown
    small: tuple              # (trials, budget, edge budget) of --small
    full: tuple               # the same at full scale
    title: str
    paper_note: str = ""      # what the paper reports beyond its table (a figure's reading)
    threshold: float = 0.95   # the whole-task success of time-to-threshold
    also_at: tuple = ()       # further success levels whose first crossings the table shows
    # Run options of the full-size table (not --small), before the command line's and part of
    # every row's key as those are: the conditions the table is about (Table 2's map and
    # teacher step). --small leaves them out: it only shows that every row runs.
    setting: tuple = ()


def curve_on_grid(npz, grid, final_success, stopped_at):
    """Per-trial whole-task success at the interactions in `grid`: the last curve point at or
    before each x; from where a trial stopped (converged, out of budget, or DiRL's search
    ended), its final evaluation, since its policies no longer change (the curve's last point
    can predate the stop: a DiRL^c path found at the stop would otherwise never show). A run
    that stopped before its first evaluation (a smoke run's budget) has no curve points."""
    out = np.zeros((len(final_success), len(grid)))
    if "eval_interactions" in npz:
        xs, ys = npz["eval_interactions"], npz["eval_success"]    # [n_points, trials]
        for i in range(len(out)):
            idx = np.searchsorted(xs[:, i], grid, side="right") - 1
            out[i] = np.where(idx >= 0, ys[np.maximum(idx, 0), i], 0.0)
    return np.where(grid >= np.asarray(stopped_at)[:, None],
                    np.asarray(final_success)[:, None], out)


def first_crossing(grid, mean_curve, threshold):
    hit = np.flatnonzero(mean_curve >= threshold)
    return float(grid[hit[0]]) if len(hit) else None


def main(table: Table, argv=None):
    ap = argparse.ArgumentParser(description=table.title)
    ap.add_argument("--small", action="store_true",
                    help="CPU size: %d trials, budget %g" % table.small[:2])
    ap.add_argument("--trials", type=int)
    ap.add_argument("--budget", type=float)
    ap.add_argument("--edge-budget", type=float, help="DiRL's per-edge budget")
    ap.add_argument("--methods", default=",".join(table.rows), help="rows to run, by name")
    ap.add_argument("--out", default=f"runs/{table.name}")
    ap.add_argument("--reuse", action="store_true",
                    help="read back rows already run with the same settings under --out, and "
                         "resume a row cut off mid-run from its checkpoint")
    ap.add_argument("--jobs", type=int, default=1,
                    help="rows run at once, each in its own process (a GPU runs these small, "
                         "latency-bound programs side by side)")
    ap.add_argument("--tag", default="",
                    help="suffix of the result files' names (a partial or off-default table)")
    ap.add_argument("--threshold", type=float, default=table.threshold,
                    help="whole-task success of the time-to-threshold figures (default "
                         f"{table.threshold:g}; LSTS stops each edge at eta, so its whole task "
                         "may never reach a high one: a lower one compares it at all)")
    ap.add_argument("--also-at", default=",".join(f"{t:g}" for t in table.also_at),
                    help="further whole-task success levels, comma-separated, whose first "
                         "crossings the table adds as columns (where the threshold may be out "
                         "of every row's reach)")
    ap.add_argument("--rows-only", action="store_true",
                    help="run (or reuse) the rows and write no table (what --jobs runs)")
    args, given = ap.parse_known_args(argv)
    run_options = given if args.small else [*table.setting, *given]
    if args.jobs < 1:
        ap.error(f"--jobs must be a positive integer, got {args.jobs}")
    if not 0 < args.threshold <= 1:
        ap.error(f"--threshold is a success rate in (0, 1], got {args.threshold:g}")
    try:
        also_at = [float(t) for t in args.also_at.split(",") if t.strip()]
    except ValueError:
        ap.error(f"--also-at is a comma-separated list of success rates, got {args.also_at!r}")
    if not all(0 < t <= 1 for t in also_at):
        ap.error(f"--also-at holds success rates in (0, 1], got {args.also_at}")
    trials, budget, edge_budget = table.small if args.small else table.full
    trials, budget = args.trials or trials, args.budget or budget
    edge_budget = args.edge_budget or edge_budget
    names = args.methods.split(",")
    unknown = [n for n in names if n not in table.rows]
    if unknown:
        ap.error(f"unknown row {unknown[0]!r}: choose from {', '.join(table.rows)}")
    grid = np.linspace(0, budget, 201)
    key = {"domain": table.domain, "trials": trials, "budget": budget,
           "edge_budget": edge_budget, "run_options": _numbers_options(run_options)}
    started = time.perf_counter()
    pending = [n for n in names
               if not (args.reuse and _saved_row(table, args.out, n, key, run_options))]
    ran = set()                   # rows just run by --jobs processes: read back, not rerun
    if args.jobs > 1 and len(pending) > 1:
        _run_parallel(table, pending, args, key, given)
        ran = set(pending)
    rows, curves, origin = [], {}, {}
    for name in names:
        saved = (_saved_row(table, args.out, name, key, run_options, warn=True)
                 if args.reuse or name in ran else None)
        if saved is None:
            saved = _run_row(table, name, os.path.join(args.out, name), key, grid, run_options,
                             args.reuse)
        rows.append(saved["row"])
        curves[name] = np.asarray(saved["curve"])
        origin[name] = saved["provenance"]
        r = saved["row"]
        print(f"{name:14s} ({r['interactions_mean']:.3g} +- {r['interactions_sd']:.2g}) success "
              f"{r['final_success_mean']:.3f} +- {r['final_success_sd']:.3f}  "
              f"{r['converged']}/{trials} converged  {r['sub_tasks'] or 'no'} sub-tasks  "
              f"{r['wall_s']:.0f} s", flush=True)
    if args.rows_only:
        return
    cards = {n: runio.recorded_devices(p) for n, p in origin.items()}
    try:
        device = runio.devices_tag([d for ds in cards.values() for d in ds])
    except ValueError as e:
        raise SystemExit(f"{table.name}: the rows under {args.out} come from different "
                         f"platforms ({e}); rerun them on one") from None
    provenance = next(iter(origin.values()))

    mean = {n: c.mean(0) for n, c in curves.items()}
    cross = {n: first_crossing(grid, mean[n], args.threshold) for n in names}
    cross_also = {f"{t:g}": {n: first_crossing(grid, mean[n], t) for n in names}
                  for t in also_at}
    baselines = [n for n in names if table.rows[n][0] not in ("lsts", "lsts_ct")]
    reached = [n for n in baselines if cross[n] is not None]
    best = min(reached, key=lambda n: cross[n]) if reached else None
    ttt = {}
    if cross.get("lsts") is not None and best:
        ttt["lsts_vs_" + best] = cross[best] - cross["lsts"]
    if None not in (cross.get("lsts"), cross.get("lsts_ct")):
        ttt["lsts_ct_vs_lsts"] = cross["lsts"] - cross["lsts_ct"]
    at = int(np.searchsorted(grid, min(T_TEST_AT, budget), side="right") - 1)
    tests = {}
    if "lsts" in curves:
        for n in names:
            if n != "lsts":
                tests[n] = welch(curves["lsts"][:, at], curves[n][:, at])

    tag = (device + ("_small" if args.small else "")
           + (f"_{args.tag}" if args.tag else ""))
    os.makedirs(RESULTS, exist_ok=True)
    base = os.path.join(RESULTS, f"{table.name}_{tag}")
    figure = base + ".png"
    _plot(grid, curves, figure, table.title, [args.threshold, *also_at])
    md = _markdown(table, rows, cross, ttt, tests, grid[at], figure, args.threshold, cross_also,
                   key["run_options"], cards)
    runio.write_bytes(base + ".md", md.encode())
    runio.write_json(base + ".json", {
        "benchmark": f"{table.name}_{table.domain}", "config": {**vars(args), **key},
        **provenance, "cards": cards,      # each row's devices; provenance is the first row's
        "total_wall_s": round(sum(r["wall_s"] for r in rows), 1),
        # this call's wall time: rows run side by side with --jobs, less than their sum
        "elapsed_s": round(time.perf_counter() - started, 1), "jobs": args.jobs, "rows": rows,
        "threshold": args.threshold, "time_to_threshold": ttt, "first_crossing": cross,
        "first_crossing_also": cross_also,
        "t_tests_at": float(grid[at]),
        "t_tests": tests, "curve_grid": grid.tolist(),
        "mean_curves": {n: v.tolist() for n, v in mean.items()}})
    print(md)
    print(f"wrote {base}.json, .md, .png")


def without_options(run_options, names):
    """`run_options` less the options in `names` (each with one value, `--opt v` or
    `--opt=v`) and their values."""
    kept, skip = [], False
    for opt in run_options:
        if skip:
            skip = False
        elif opt in names:
            skip = True
        elif opt.split("=")[0] not in names:
            kept.append(opt)
    return kept


def _numbers_options(run_options):
    """`run_options` less LAYOUT_OPTIONS and their values: the options a row's numbers depend
    on, which --reuse compares."""
    return without_options(run_options, LAYOUT_OPTIONS)


def welch(a, b) -> dict:
    """Welch's unpaired t-test of samples `a` against `b`. Two samples without spread (every
    trial at the budget, or at success 0, as in a smoke run) are decided here, where scipy
    would warn of precision loss and give NaN or infinity: t = 0, p = 1 for the same value,
    t = +-inf, p = 0 for two. Where only one sample has no spread (DiRL's success of 1.0 in
    every trial), its variance is exactly 0 and scipy's test exact, so its warning is silenced.
    A single trial against several has no variance to test: t = 0, p = 1 as well."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        gap = a[0] - b[0]
        return {"t": float(np.sign(gap) * np.inf) if gap else 0.0, "p": 0.0 if gap else 1.0}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        r = stats.ttest_ind(a, b, equal_var=False)
    return {"t": float(np.nan_to_num(r.statistic, nan=0.0)),
            "p": float(np.nan_to_num(r.pvalue, nan=1.0))}


def sci(mean, sd) -> str:
    """Interactions as the tables print them: (m +- sd)e6."""
    return f"({mean / 1e6:.2f} +- {sd / 1e6:.2f})e6"


def _run_parallel(table, names, args, key, given):
    """Run rows `names` in `args.jobs` processes at once (`main` with --rows-only, one row
    each; spawned, so that no process inherits another's JAX state); a row that fails stops
    the table with its name. `given`: the command line's run options (each process adds the
    table's setting itself, as this one did, unless --small)."""
    argv = ["--trials", str(key["trials"]), "--budget", repr(key["budget"]),
            "--edge-budget", repr(key["edge_budget"]), "--out", args.out, "--reuse",
            "--rows-only", *(["--small"] if args.small else []), *given]
    # every process would take 75 % of the GPU's memory up front
    os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    spawn = multiprocessing.get_context("spawn")
    waiting, running, failed = list(names), {}, []
    while waiting or running:
        while waiting and len(running) < args.jobs:
            name = waiting.pop(0)
            running[name] = spawn.Process(target=main, args=(table, argv + ["--methods", name]))
            running[name].start()
        time.sleep(0.5)
        for name, proc in list(running.items()):
            if not proc.is_alive():
                del running[name]
                if proc.exitcode:
                    failed.append(name)
    if failed:
        raise SystemExit(f"rows {', '.join(failed)} failed (their output is above)")


def _run_row(table, name, out, key, grid, run_options, resume=False):
    """One row's run: its table entry, per-trial curve on `grid`, provenance; saved in `out`.
    The run checkpoints every CHECKPOINT_EVERY teacher steps and CHECKPOINT_SECONDS seconds;
    with `resume`, a run cut off with the same configuration goes on from its checkpoint (its
    wall time adds up)."""
    cfg = _row_config(table, name, out, key, run_options)
    s = run(cfg, resume=out if resume and _same_run(out, cfg) else None)
    # table_row.json now holds the row
    shutil.rmtree(os.path.join(out, "checkpoints"), ignore_errors=True)
    inter = np.array([t["interactions"] for t in s["trials"]], float)
    final = np.array([t["final_success"] for t in s["trials"]])
    curve = curve_on_grid(np.load(os.path.join(out, "curves.npz")), grid, final, inter)
    row = {"method": name, "trials": key["trials"],
           "converged": int(sum(t["converged"] for t in s["trials"])),
           "interactions_mean": float(inter.mean()), "interactions_sd": float(inter.std()),
           "final_success_mean": float(final.mean()), "final_success_sd": float(final.std()),
           "sub_tasks": s["settings"]["sub_tasks"], "wall_s": s["wall_s"],
           "paper": table.paper.get(name), "settings": s["settings"]}
    with open(os.path.join(out, "config.json")) as f:    # run() records the devices it used
        devices = json.load(f)["devices"]
    saved = {"key": key, "row": row, "curve": curve.tolist(),
             "provenance": {**runio.provenance(), "devices": devices}}
    runio.write_json(os.path.join(out, "table_row.json"), saved)
    return saved


def _row_config(table, name, out, key, run_options):
    """The configuration of row `name` at `key`'s settings, writing to `out`."""
    method, options = table.rows[name]
    cfg, _ = parse_config(["--domain", table.domain, "--method", method, "--trials",
                           str(key["trials"]), "--seed", "0", "--budget", str(key["budget"]),
                           "--out", out, "--progress", "false",
                           "--checkpoint-every", str(CHECKPOINT_EVERY),
                           "--checkpoint-seconds", str(CHECKPOINT_SECONDS),
                           "--eval-every", "10", "--eval-growth", "1.05",
                           "--edge-budget", str(key["edge_budget"]),
                           *options, *run_options])
    return cfg


def _saved_row(table, out, name, key, run_options=(), warn=False):
    """Row `name`'s saved file under `out` if it was made with `key`'s settings, else None.
    The edge budget counts only for the methods it changes (DiRL, DiRL^c), so that a table
    that reruns DiRL^c at another cap reads the other rows back. The key holds the table's
    settings, not the row's own options (bench_panda's come from a preset that may change):
    with `warn`, a row whose config.json beside it names other values than the row would run
    now is still read back, and the options that differ are printed."""
    path = os.path.join(out, name, "table_row.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        saved = json.load(f)
    ignored = () if METHODS[table.rows[name][0]].uses_edge_budget else ("edge_budget",)
    kept = lambda k: {n: v for n, v in k.items() if n not in ignored}  # noqa: E731
    if kept(saved.get("key", {})) != kept(key):
        return None
    drift = warn and config_drift(os.path.join(out, name),
                                  _row_config(table, name, out, key, run_options))
    if drift:
        print(f"{table.name}: row {name} under {out} ran with other values of "
              f"{', '.join(drift)} than the row runs now; read back all the same (run it again "
              "without --reuse to replace it)", file=sys.stderr)
    return saved


# A run's options that say where and how it ran, not what it computed: a row read back from
# another folder (results gathered from runs/), checkpointed at other times, or run with
# another --unroll (LAYOUT_OPTIONS) or over devices (tests/test_run.py: sharding changes no
# number) holds the same numbers.
BOOKKEEPING = ("out", "progress", "checkpoint_every", "checkpoint_seconds", "unroll", "shard")


def config_drift(run_dir, cfg) -> list:
    """The options (BOOKKEEPING aside) whose values in `run_dir`'s config.json differ from
    `cfg`'s; a record without an option added since compares as RunConfig.from_dict reads it.
    Nothing where the folder holds no config.json (tables of earlier sessions kept only
    table_row.json); ["config.json (unreadable)"] where it holds one this code cannot read."""
    try:
        with open(os.path.join(run_dir, "config.json")) as f:
            then = RunConfig.from_dict(json.load(f)["config"]).to_dict()
    except FileNotFoundError:
        return []
    except (OSError, ValueError, KeyError, TypeError):
        return ["config.json (unreadable)"]
    then, now = _as_recorded(then), _as_recorded(cfg.to_dict())
    return sorted(k for k in then.keys() | now.keys()
                  if k not in BOOKKEEPING and then.get(k) != now.get(k))


def _as_recorded(config: dict) -> dict:
    """A RunConfig's dict as a run's config.json holds it (tuples as lists, and so on)."""
    return json.loads(json.dumps(config, default=runio._plain))


def _same_run(out, cfg) -> bool:
    """Whether `out` holds a checkpoint of a run with exactly `cfg`."""
    try:
        with open(os.path.join(out, "config.json")) as f:
            return (json.load(f)["config"] == _as_recorded(cfg.to_dict())
                    and os.path.exists(os.path.join(out, "checkpoints", "last.pkl")))
    except (OSError, ValueError, KeyError):
        return False


def _markdown(table, rows, cross, ttt, tests, at, figure, threshold, cross_also, options,
              cards=None):
    also = "".join(f" crosses {float(t):.0%} at |" for t in cross_also)
    lines = ["| row | interactions | success | converged | sub-tasks | paper interactions | "
             f"paper success | crosses {threshold:.0%} at |{also}",
             "|---|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * len(cross_also)]
    shown = lambda c: f"{c:.3g}" if c is not None else "never"  # noqa: E731
    for r in rows:
        p_int, p_sd, p_succ = r["paper"] or (None, None, None)
        reported = (sci(p_int, p_sd) if p_int else "did not converge") if r["paper"] else "-"
        c = cross[r["method"]]
        lines.append(f"| {r['method']} | {sci(r['interactions_mean'], r['interactions_sd'])} | "
                     f"{r['final_success_mean']:.3f} +- {r['final_success_sd']:.3f} | "
                     f"{r['converged']}/{r['trials']} | {r['sub_tasks'] or 'whole task'} | "
                     f"{reported} | "
                     f"{p_succ if p_succ is not None else '-'} | {shown(c)} |"
                     + "".join(f" {shown(by[r['method']])} |" for by in cross_also.values()))
    # a difference needs both ends: say which end is missing (with LSTS crossing and no
    # figure, main found no baseline that crosses)
    if ttt:
        gaps = ", ".join(f"{k}: {v:.3g}" for k, v in ttt.items())
    elif all(c is None for c in cross.values()):
        gaps = "not reached"
    elif cross.get("lsts") is None:
        gaps = "LSTS's mean curve does not cross it"
    else:
        gaps = "no baseline's mean curve crosses it"
    lines += ["", f"Time to threshold ({threshold:.0%} whole-task success, mean curves): " + gaps,
              "", f"Welch t-tests of success at {at:.3g} interactions, LSTS against:", ""]
    lines += (["| row | t | p |", "|---|---:|---:|"]
              + [f"| {n} | {v['t']:.2f} | {v['p']:.3g} |" for n, v in tests.items()]
              if tests else ["none: the table has no LSTS row, or no row beside it"])
    lines += ["", f"Curves: {os.path.basename(figure)}", ""]
    if options:              # the setting (and the command line's): what every row ran under
        lines += [f"Every row ran with `{' '.join(options)}`.", ""]
    if cards and len({runio.device_tag(d) for ds in cards.values() for d in ds}) > 1:
        lines += [_cards_line(cards), ""]
    if table.paper_note:
        lines += [f"The paper: {table.paper_note}", ""]
    return "\n".join(lines)


def _cards_line(cards):
    """Which card each row trained on, for a table whose rows did not all run on one: the
    interaction counts compare across cards, their wall times do not."""
    named = "; ".join(f"{n} on {' then '.join(runio.device_tag(d) for d in ds)}"
                      for n, ds in cards.items())
    return f"Rows ran on more than one card ({named}): compare their wall times only on one."


def _plot(grid, curves, path, title, levels):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lsts_jax.spec.graph import atomic_savefig
    fig, ax = plt.subplots(figsize=(7, 4))
    for n, c in curves.items():
        mu, sd = c.mean(0), c.std(0)
        ax.plot(grid, mu, label=n)
        ax.fill_between(grid, np.clip(mu - sd, 0, 1), np.clip(mu + sd, 0, 1), alpha=0.15)
    for level in levels:
        ax.axhline(level, ls=":", color="0.5")
    ax.set_xscale("log")      # converging methods finish two orders of magnitude before the budget
    ax.set_xlim(grid[1], grid[-1])
    ax.set_xlabel("training interactions (log scale)")
    ax.set_ylabel("whole-task success from S0")
    ax.set_title(f"{title}: mean and one sd over trials")
    ax.legend(fontsize=7)
    atomic_savefig(fig, path)
    plt.close(fig)

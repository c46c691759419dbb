"""`python -m lsts_jax.spec "FORMULA" [--predicates a,b,c] [--json | --dot | --png FILE]`.

Without an output flag it prints a readable summary of the abstract graph and reward machine.
A bad formula or an unknown predicate prints one message on stderr and exits 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from . import SpecError, compile_spec, pred_text


def _summary(c) -> str:
    g, rm = c.graph, c.reward_machine
    lines = [f"spec: {c.spec}",
             f"abstract graph: {g.num_nodes} nodes, {len(g.edges)} edges, {g.num_paths} "
             f"q0 -> F paths; initial q{g.initial}, final {', '.join(f'q{f}' for f in g.final)}"]
    for i, e in enumerate(g.edges):
        cons = ", ".join(pred_text(x) for x in e.constraints)
        lines.append(f"  e{i}: q{e.src} -> q{e.dst}  reach {pred_text(e.reach)}  "
                     f"constraints [{cons}]")
    lines.append(f"reward machine: {rm.num_states} states over props ({', '.join(rm.props)}); "
                 f"accepting {list(rm.accepting)}, sink {rm.sink}, "
                 f"distance to acceptance {rm.distance.tolist()}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m lsts_jax.spec",
                                 description="Compile a SPECTRL formula to its abstract graph "
                                             "and reward machine.")
    ap.add_argument("formula", help="the specification in the text syntax")
    ap.add_argument("--predicates", help="comma-separated predicate names the domain defines "
                                         "(also fixes the reward machine's prop order)")
    out = ap.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print graph and reward machine as JSON")
    out.add_argument("--dot", action="store_true", help="print the graph as Graphviz DOT")
    out.add_argument("--png", metavar="FILE", help="draw the graph to a PNG file")
    args = ap.parse_args(argv)
    predicates = None
    if args.predicates is not None:
        predicates = [p.strip() for p in args.predicates.split(",") if p.strip()]
        bad = [p for p in predicates if not p.isidentifier()]
        if bad:
            print(f"error: --predicates: {bad[0]!r} is not a valid predicate name",
                  file=sys.stderr)
            return 2
    try:
        c = compile_spec(args.formula, predicates)
    except SpecError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(c.to_json(), indent=2))
    elif args.dot:
        print(c.graph.to_dot(), end="")
    elif args.png:
        try:
            c.graph.draw_png(args.png, title=str(c.spec))
        except OSError as err:
            print(f"error: cannot write {args.png}: {err.strerror}", file=sys.stderr)
            return 2
        print(f"wrote {args.png}")
    else:
        print(_summary(c))
    return 0


if __name__ == "__main__":
    sys.exit(main())

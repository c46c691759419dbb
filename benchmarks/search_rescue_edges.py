"""Search and rescue: how often an untrained (uniform-random) policy succeeds on each edge.

    python -m benchmarks.search_rescue_edges                 # 2048 episodes of 500 steps per edge
    python -m benchmarks.search_rescue_edges --key hall      # the hall-key variant

LSTS trains a fresh policy per edge, so an edge's first successes come from near-random
behaviour, and an edge whose random success rate is zero can wait for them for a long time. This
measures that rate for the edges of the four feasible orders (docs/SEARCH_RESCUE.md) that can be
reached by replaying hand-written action strings through the engine, in the layout as drawn:
each edge's start is the state its source node's route ends in (the agent where the last goal
came true), which is where a chain-mode reset puts a trained prefix. An episode follows the
task layer's reach-avoid rule: it succeeds when the edge's goal holds first, and fails when
another unmet goal holds first, on lava, or after ``--steps`` steps (the domain's allocation).
Every route is checked on replay: its goals must come true in its order and nothing else.

Writes ``benchmarks/results/search_rescue_edges_<device>.json`` (config, versions, device, seed)
and prints a table.
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax import runio
from lsts_jax.domains.search_rescue import ALLOCATED, KEY_MAPS
from lsts_jax.envs.gridworld import GridWorld, make, parse_map
from lsts_jax.envs.gridworld.maps import SEARCH_RESCUE

RESULTS = Path(__file__).resolve().parent / "results"
GOALS = {"D": "door_open", "E": "has_extinguisher", "F": "fire_out", "S": "survivor_saved",
         "X": "at_exit"}
# Action letters: L left, R right, F forward, P pickup, T toggle, X spray, V save.
EXT_FROM_DOOR = "RFFFFFFRFFFFLP"                   # from the open door to the extinguisher
EXT_FROM_START = "FRFFLFFLFFRFFFFLP"              # from the start straight to the extinguisher
FIRE, SURVIVOR = "LFFFFLFFFFFFLXFX", "FFFLV"       # from the extinguisher; from the fire
EXIT = "LFFFFFFLFFRFFF"                            # from the survivor, the door open
EXIT_FROM_DOOR = "FFLFFRFFF"                       # from the door just opened
# per key place (the domain's `key` option): from the start to the key and the open door, and
# from the survivor to the key and the open door
KEY_ROUTES = {"corner": ("LFFLFP" "LFFFFLFFFFRFFFFRT",
                         "LFFFFRFFFFLFFRFFFFLFFP" "LLFFRFFFFLFFRFFFFRT"),
              "hall": ("FRFFLFFRFFFFP" "RT", "LFFFFLP" "RT")}


def routes(key: str) -> dict[str, str]:
    """Node (goals met, in order; X the exit) -> the route from the start that reaches it."""
    door, door_from_survivor = KEY_ROUTES[key]
    efs = EXT_FROM_START + FIRE + SURVIVOR
    defs = door + EXT_FROM_DOOR + FIRE + SURVIVOR
    return {"": "", "D": door, "DE": door + EXT_FROM_DOOR, "DEF": door + EXT_FROM_DOOR + FIRE,
            "DEFS": defs, "DEFSX": defs + EXIT, "E": EXT_FROM_START, "EF": EXT_FROM_START + FIRE,
            "EFS": efs, "EFSD": efs + door_from_survivor,
            "EFSDX": efs + door_from_survivor + EXIT_FROM_DOOR}


# the edges measured: (source node, goal); route lengths where a route reaches the target
EDGES = (("", "D"), ("", "E"), ("D", "E"), ("DE", "F"), ("DEF", "S"), ("DEFS", "X"),
         ("E", "D"), ("E", "F"), ("EF", "S"), ("EF", "D"), ("EFS", "D"), ("EFSD", "X"))


_ACTIONS = parse_map(SEARCH_RESCUE).actions
CODE = {c: _ACTIONS.index(a) for c, a in zip("LRFPTXV", (
    "left", "right", "forward", "pickup", "toggle", "spray", "save"))}
# envs compare by value, so every map's replays and every edge's episodes share one compile each
_step = jax.jit(GridWorld.step_env, static_argnums=0)
_place = jax.jit(GridWorld.place, static_argnums=0)


def replay(env, params, route: str):
    """The state after ``route`` from the reset state, checking that its goals come true in the
    route's node order (the letters of its key in `routes`) and that no lava is touched."""
    _, state = env.reset(jax.random.key(0), params)
    state = state.replace(grid=_place(env, params.grid, jnp.zeros(2, jnp.int32)))  # as drawn
    order = []
    for a in route:
        _, state, _, _, info = _step(env, jax.random.key(0), state, CODE[a], params)
        labels = dict(zip(env.predicate_names, np.asarray(info["labels"])))
        assert not labels["lava"], route
        order += [k for k, g in GOALS.items() if labels[g] and k not in order]
    return state, "".join(order)


@functools.partial(jax.jit, static_argnums=(0, 6))
def _successes(env, params, state, target, others, keys, steps):
    """Per key, whether a uniform-random episode of ``steps`` steps from ``state`` meets label
    ``target`` before any label in the mask ``others``, lava, or the end."""
    lava = env.predicate_names.index("lava")

    def episode(key):
        def body(carry, k):
            s, done, won = carry
            k_act, k_step = jax.random.split(k)
            a = jax.random.randint(k_act, (), 0, env.num_actions)
            _, s, _, _, info = env.step_env(k_step, s, a, params)
            lab = info["labels"]
            failed = jnp.any(lab & others) | lab[lava]
            won = won | (~done & lab[target] & ~failed)
            return (s, done | lab[target] | failed, won), None

        return jax.lax.scan(body, (state, False, False), jax.random.split(key, steps))[0][2]

    return jax.vmap(episode)(keys)


def success_rate(env, params, state, node: str, goal: str, episodes: int, steps: int, key):
    """Fraction of ``episodes`` uniform-random episodes from ``state`` that meet ``goal`` before
    any other goal not in ``node``, lava, or the end of ``steps`` steps."""
    names = env.predicate_names
    others = np.zeros(len(names), bool)
    others[[names.index(GOALS[k]) for k in "DEFS" if k not in node + goal]] = True
    won = _successes(env, params, state, names.index(GOALS[goal]), jnp.asarray(others),
                     jax.random.split(key, episodes), steps)
    return float(won.mean())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=2048)
    ap.add_argument("--steps", type=int, default=ALLOCATED, help="steps per episode")
    ap.add_argument("--key", choices=list(KEY_MAPS), default="corner",
                    help="where the key lies (the domain's key option)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path,
                    help="JSON path (default results/search_rescue_edges_<device>.json)")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.steps < 1:
        ap.error("--episodes and --steps must be positive")
    env, params = make(KEY_MAPS[args.key])
    table = routes(args.key)
    states = {}
    for node, route in table.items():  # every route, also those no edge starts from
        states[node], met = replay(env, params, route)
        assert met == node, f"route {node!r} met {met!r}"
    rows = []
    for i, (node, goal) in enumerate(EDGES):
        state = states[node]
        target = table.get(node + goal)
        rate = success_rate(env, params, state, node, goal, args.episodes, args.steps,
                            jax.random.fold_in(jax.random.key(args.seed), i))
        rows.append({"edge": f"{node or 'q0'} -> {node + goal}", "source": node, "goal": goal,
                     "route_steps": len(target) - len(table[node]) if target else None,
                     "random_success": rate})
    device = runio.device_tag()
    suffix = "" if args.key == "corner" else f"_{args.key}_key"
    out = args.out or RESULTS / f"search_rescue_edges{suffix}_{device}.json"
    created = runio.utc_now()
    config = {"episodes": args.episodes, "steps": args.steps, "seed": args.seed,
              "policy": "uniform random over the 7 actions", "layout": "as drawn",
              "key": args.key, "map": KEY_MAPS[args.key], "routes": table}
    runio.write_json(str(out), {"benchmark": "search_rescue_edges", "created": created,
                                "config": config, **runio.provenance(), "rows": rows})
    print(f"Uniform-random success per edge, {args.episodes} episodes of {args.steps} steps "
          f"(D door, E extinguisher, F fire, S survivor, X exit)")
    print(f"{'edge':<16} {'route steps':>11} {'random success':>15}")
    for r in rows:
        steps = "-" if r["route_steps"] is None else str(r["route_steps"])
        print(f"{r['edge']:<16} {steps:>11} {r['random_success']:>15.4f}")
    print(f"wrote {out}")
    return rows


if __name__ == "__main__":
    main()

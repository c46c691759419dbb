"""Panda push: how often the HER Student's exploration touches a cube, by the end effector's start.

    python -m benchmarks.panda_exploration                    # 64 episodes per start height
    python -m benchmarks.panda_exploration --episodes 256 --heights home 0.10 0.02 push

HER learns `achieve p1` only from episodes in which cube 1 moved: relabelling with the cube's
achieved positions turns a still cube's transitions into goals met at every step, which teach
nothing about pushing. So the rate at which untrained exploration moves a cube bounds how fast
the first edge can start to learn, as the random success per edge did for search and rescue
(benchmarks/search_rescue_edges.py). Each episode is one sub-task allocation (50 control
steps) from a reset, the first edge's start in chain mode, with the HER Student's exploration
around an actor output of zero (an untrained actor's is small): with probability
``random_eps`` a uniform action, else Gaussian noise of std ``noise_eps``, both from
``HERConfig``'s defaults. A start is an environment start keyframe (``home``, the end effector
0.33 m above the table, ``low`` or ``push``: envs/panda/layout.py STARTS; ``push`` keeps the
cubes clear of the fingers at reset), or a height in metres, reached from ``home`` by up to
``--descend`` straight descents at the full 5 cm per step before the episode (onto a cube, if
one was drawn under the fingers); FetchPush's gripper starts about 0.1 m above its object.
``planar`` is the planar surrogate (envs/planar_push: the same layouts as ``push``, a point
pusher at pushing height, no arm or physics engine), to compare its exploration with Panda's.

Per start: the fraction of episodes in which a cube moved more than 1 cm (cube 1, either
cube), in which ``p1`` held at some step, and the fraction of all transitions that moved cube 1
(what HER's sampling can draw on). Writes ``benchmarks/results/panda_exploration_<device>.json``
(config, versions, device, seed), after every start, and prints a table. MJX on this 2-core
CPU compiles the step in about two minutes (once per keyframe) and takes about 30 s a step of
64 envs (the default run: 80 minutes); a GPU steps thousands of envs a second
(panda_env_gpu-h200.json).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax import runio
from lsts_jax.domains.panda import STEPS_PER_SUBTASK
from lsts_jax.envs.panda.layout import GRIPPERS, STARTS   # without MuJoCo: planar needs none
from lsts_jax.student.her import HERConfig, ddpg_exploration

RESULTS = Path(__file__).resolve().parent / "results"
MOVED = 0.01      # a cube counts as moved once its centre is this far (m) from where it began


def descent(obs, height: float):
    """float[n, 4]: straight down (or up) towards ``height``, at most 5 cm a step, gripper open."""
    from lsts_jax.envs.panda import OBS
    from lsts_jax.envs.panda.layout import MAX_DISPLACEMENT

    dz = jnp.clip((height - obs[:, OBS["ee_pos"]][:, 2]) / MAX_DISPLACEMENT, -1.0, 1.0)
    return jnp.zeros((obs.shape[0], 4)).at[:, 2].set(dz).at[:, 3].set(-1.0)


def explore_from(env, params, step, obs_layout, height, episodes, steps, descend, cfg, key):
    """Statistics of ``episodes`` exploration episodes of ``steps`` steps started at ``height``
    (a float, or None for the env's start); ``obs_layout``: the env's observation slices
    (``OBS`` of envs/panda or envs/planar_push; positions have 3 or 2 coordinates)."""
    OBS = obs_layout
    dim = OBS["ee_pos"].stop - OBS["ee_pos"].start
    k_reset, k_run = jax.random.split(key)
    obs, state = jax.vmap(env.reset_env, in_axes=(0, None))(
        jax.random.split(k_reset, episodes), params)
    for _ in range(descend if height is not None else 0):
        obs, state, _, _, _ = step(state, descent(obs, height))
    start_z = np.asarray(obs[:, OBS["ee_pos"]][:, 2]) if dim == 3 else None
    cubes0 = np.asarray(obs[:, OBS["object_pos"]]).reshape(episodes, 2, dim)
    moved_far = np.zeros((episodes, 2))
    moving_steps = np.zeros(episodes)
    p1 = np.zeros(episodes, bool)
    prev = cubes0
    for t in range(steps):
        action = ddpg_exploration(jnp.zeros((episodes, env.num_actions)),
                                  jax.random.fold_in(k_run, t), cfg)
        obs, state, _, _, info = step(state, action)
        cubes = np.asarray(obs[:, OBS["object_pos"]]).reshape(episodes, 2, dim)
        moved_far = np.maximum(moved_far, np.linalg.norm(cubes - cubes0, axis=-1))
        moving_steps += np.linalg.norm(cubes[:, 0] - prev[:, 0], axis=-1) > 1e-3
        p1 |= np.asarray(info["labels"][:, 0])
        prev = cubes
    moved = moved_far > MOVED
    return {"start_height": height,
            "start_z_mean": None if start_z is None else float(start_z.mean()),
            "cube1_moved": float(moved[:, 0].mean()), "any_cube_moved": float(moved.any(1).mean()),
            "p1_held": float(p1.mean()),
            "cube1_moving_transitions": float(moving_steps.sum() / (episodes * steps))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=64, help="episodes per start height")
    ap.add_argument("--steps", type=int, default=STEPS_PER_SUBTASK, help="steps per episode")
    ap.add_argument("--heights", nargs="+", default=["home", "0.10", "0.02"],
                    help="end-effector start heights (m), start keyframes (home, low, push), "
                         "or planar (the planar surrogate)")
    ap.add_argument("--descend", type=int, default=8,
                    help="straight steps to reach a start height before the episode")
    ap.add_argument("--gripper", default="action", choices=GRIPPERS,
                    help="the arm's gripper rule: the action's a[3], which exploration "
                         "flips, or blocked closed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path,
                    help="JSON path (default results/panda_exploration_<device>.json)")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.steps < 1 or args.descend < 0:
        ap.error("--episodes and --steps must be positive and --descend not negative")

    try:  # a keyframe name (or planar): reset there; a height: reset at home, then descend
        starts = [(h, None) if h in STARTS or h == "planar" else ("home", float(h))
                  for h in args.heights]
    except ValueError:
        ap.error(f"--heights takes metres, {', '.join(STARTS)} or planar, "
                 f"got {' '.join(args.heights)!r}")
    steppers = {}

    def stepper(keyframe):
        """(env, params, step, obs layout) with resets at ``keyframe``; one compile each."""
        if keyframe not in steppers:
            if keyframe == "planar":
                from lsts_jax.envs import planar_push
                env, params = planar_push.make(max_steps=args.descend + args.steps)
                layout = planar_push.OBS
            else:
                from lsts_jax.envs.panda import OBS as layout
                from lsts_jax.envs.panda import make
                env, params = make(max_steps=args.descend + args.steps, start=keyframe,
                                   gripper=args.gripper)
            vstep = jax.jit(jax.vmap(env.step_env, in_axes=(None, 0, 0, None)))
            steppers[keyframe] = (env, params, lambda state, action: vstep(
                jax.random.key(0), state, action, params), layout)  # the step draws nothing
        return steppers[keyframe]

    cfg = HERConfig()
    out = args.out or RESULTS / f"panda_exploration_{runio.device_tag()}.json"
    created = runio.utc_now()
    config = {"episodes": args.episodes, "steps": args.steps, "descend": args.descend,
              "seed": args.seed, "moved_m": MOVED, "noise_eps": cfg.noise_eps,
              "random_eps": cfg.random_eps, "gripper": args.gripper,
              "policy": "HERStudent exploration around an actor output of zero"}
    rows = []
    for i, (keyframe, h) in enumerate(starts):  # written after every start: a cut-off run
        env, params, step, obs_layout = stepper(keyframe)  # keeps its rows
        row = explore_from(env, params, step, obs_layout, h, args.episodes, args.steps,
                           args.descend, cfg, jax.random.fold_in(jax.random.key(args.seed), i))
        rows.append({"start": args.heights[i], **row})
        runio.write_json(str(out), {"benchmark": "panda_exploration", "created": created,
                                    "config": config, **runio.provenance(), "rows": rows})
    print(f"Exploration from reset, {args.episodes} episodes of {args.steps} control steps "
          f"(noise {cfg.noise_eps}, random {cfg.random_eps})")
    print(f"{'start':>6} {'ee z':>6} {'cube 1 moved':>13} {'a cube moved':>13} {'p1 held':>8} "
          f"{'cube 1 moving steps':>20}")
    for r in rows:
        z = "-" if r["start_z_mean"] is None else f"{r['start_z_mean']:.3f}"
        print(f"{r['start']:>6} {z:>6} {r['cube1_moved']:>13.3f} "
              f"{r['any_cube_moved']:>13.3f} {r['p1_held']:>8.3f} "
              f"{r['cube1_moving_transitions']:>20.4f}")
    print(f"wrote {out}")
    return rows


if __name__ == "__main__":
    main()

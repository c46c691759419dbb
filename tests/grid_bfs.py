"""Breadth-first search over the real, jitted ``step_env`` of a gridworld, for tests that prove
optimal action counts (tests/test_gridworld_bfs.py) and which sub-goal orders a map allows
(tests/test_search_rescue.py).

A search node is an engine state plus a *tag*, a row of uint8 that the caller's ``advance``
rule updates from each successor's labels (empty for a plain search; the sub-goals reached so
far, in order, for a product with the task's lattice). States are compared by everything but
the time, so the search is exhaustive over a finite space and ends when no node is new.
"""

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax.envs.gridworld import objects as O


class Expander:
    """All successors of a batch of states, one compiled call per ``chunk`` states: padding to
    a fixed chunk lets one compile serve every layer and every start map of the env."""

    def __init__(self, env, chunk=256):
        self.env, self.chunk = env, chunk
        actions = jnp.arange(env.num_actions)

        @jax.jit
        def expand(states, params):
            step = lambda s, a: env.step_env(jax.random.key(0), s, a, params)  # noqa: E731
            _, nxt, _, term, info = jax.vmap(
                lambda s: jax.vmap(lambda a: step(s, a))(actions))(states)
            return nxt, term, info["labels"]

        self._expand = expand

    def __call__(self, states, params):
        """(successors, terminated, labels) on the host, action-major within each state:
        successor ``i * A + a`` is state ``i`` after action ``a``."""
        n, parts = len(states.time), []
        for i in range(0, n, self.chunk):
            part = jax.tree.map(lambda x: _pad(x[i:i + self.chunk], self.chunk), states)
            m = min(self.chunk, n - i) * self.env.num_actions
            out = jax.device_get(self._expand(part, params))
            parts.append(jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:])[:m], out))
        return jax.tree.map(lambda *xs: np.concatenate(xs), *parts)


def _pad(x, size):
    return np.concatenate([x, np.repeat(x[:1], size - len(x), 0)]) if len(x) < size else x


def state_keys(states, tags, cells):
    """Hashable bytes per node: the grid's ``cells`` (flat indices), position, direction, hands
    and tag; not the time."""
    n, h, w, c = states.grid.shape
    grid = np.take(states.grid.reshape(n, h * w, c), cells, axis=1)
    rows = np.concatenate([grid.reshape(n, -1),
                           states.pos.astype(np.uint8), states.dir[:, None].astype(np.uint8),
                           states.carry, tags], axis=1)
    return [r.tobytes() for r in rows]


def stack(states):
    """A list of single states as one host batch."""
    return jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *states)


def layers(expand, params, starts, tags, advance):
    """Yield ``(depth, tags, labels, alive)`` of the nodes first met at each depth 1, 2, ...
    from the batch ``starts`` (tags: uint8[N, T]). ``advance(tags, labels, terminated) ->
    (tags, alive)`` gives each successor's tag and whether to expand it further; a node is new
    once, at its fewest actions from the nearest start. No action changes a wall, so the keys
    leave out the cells that are walls in every start (half of a building)."""
    cells = np.flatnonzero((starts.grid[..., O.OBJ] != O.WALL).any(0))
    seen = set(state_keys(starts, tags, cells))
    front, depth = starts, 0
    while len(tags):
        depth += 1
        nxt, term, lab = expand(front, params)
        tags, alive = advance(np.repeat(tags, expand.env.num_actions, 0), lab, term)
        keys = state_keys(nxt, tags, cells)
        new = np.fromiter((k not in seen and not seen.add(k) for k in keys), bool, len(keys))
        yield depth, tags[new], lab[new], alive[new]
        grow = new & alive
        front, tags = jax.tree.map(lambda x: x[grow], nxt), tags[grow]


def distance(expand, params, start, goal):
    """Fewest actions from ``start`` to a state where every label index in ``goal`` holds."""
    def advance(tags, labels, terminated):
        return tags, ~terminated

    starts = stack([start])
    for depth, _, labels, _ in layers(expand, params, starts, np.zeros((1, 0), np.uint8),
                                         advance):
        if labels[:, goal].all(-1).any():
            return depth
    raise AssertionError("goal not reached")

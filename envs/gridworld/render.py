"""Drawing gridworld states: text for terminals and tests, RGB arrays (numpy), PNG and GIF.

Host-side and numpy-only, so drawing never triggers a compile. Text uses the map legend of
:mod:`.maps` (one character a cell), with doors by state (``D`` locked, ``d`` closed, ``/``
open) and the agent as ``> v < ^``.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from PIL import Image

from . import objects as O
from .maps import LEGEND

_CHAR = {code: ch for ch, code in LEGEND.items()}
_AGENT_CHAR = ">v<^"
_RGB = {"red": (255, 0, 0), "green": (0, 255, 0), "blue": (0, 0, 255),
        "purple": (112, 39, 195), "yellow": (255, 255, 0), "grey": (100, 100, 100)}
_PALETTE = np.array([_RGB[c] for c in O.COLOURS], dtype=np.float32)


def _np(state):
    return jax.tree.map(np.asarray, state)


def describe_item(env, item) -> str:
    """'key(yellow, easy_key)' for a (object, colour, name id) triple; 'nothing' if empty."""
    obj, colour, name = (int(v) for v in item)
    if obj == O.EMPTY:
        return "nothing"
    named = f", {env.names[name - 1]}" if name else ""
    return f"{O.OBJECT_NAMES[obj]}({O.COLOURS[colour]}{named})"


def render_text(env, state) -> str:
    """The grid as text, then a line with the time, direction and carried item."""
    s = _np(state)
    rows = []
    for y in range(env.height):
        row = []
        for x in range(env.width):
            obj, _, door, _ = s.grid[y, x]
            if (x, y) == tuple(s.pos):
                row.append(_AGENT_CHAR[int(s.dir)])
            elif obj == O.DOOR:
                row.append("/dD"[door])
            else:
                row.append(_CHAR[int(obj)])
        rows.append("".join(row))
    rows.append(f"t={int(s.time)} facing {O.DIRECTIONS[int(s.dir)]}, "
                f"carrying {describe_item(env, s.carry)}")
    return "\n".join(rows)


def _tile_masks(t):
    """Pixel-centre coordinates (u right, v down) in [0, 1] of a t x t tile."""
    c = (np.arange(t) + 0.5) / t
    return np.meshgrid(c, c)


def _draw_object(u, v, obj, colour, door):
    """RGB float tile of one cell's object, drawn from rectangles, circles and triangles."""
    img = np.zeros(u.shape + (3,), np.float32)
    col = _PALETTE[colour]
    rect = lambda x0, x1, y0, y1: (u >= x0) & (u <= x1) & (v >= y0) & (v <= y1)
    disc = lambda cx, cy, r: (u - cx) ** 2 + (v - cy) ** 2 <= r * r
    if obj in (O.WALL, O.GOAL):
        img[:] = col
    elif obj == O.FLOOR:
        img[rect(0.03, 1, 0.03, 1)] = col / 2
    elif obj == O.LAVA:
        img[:] = (255, 128, 0)
        for y in (0.3, 0.5, 0.7):  # three dark wave lines
            img[np.abs(v - y - 0.05 * np.sin(u * 12)) < 0.03] = 0
    elif obj == O.DOOR:
        if door == O.OPEN:
            img[rect(0.88, 1, 0, 1)] = col
        else:
            img[:] = col
            img[rect(0.06, 0.94, 0.06, 0.94)] = 0.45 * col if door == O.LOCKED else 0
            img[rect(0.52, 0.75, 0.5, 0.56) if door == O.LOCKED else disc(0.75, 0.5, 0.08)] = col
    elif obj == O.KEY:
        img[rect(0.5, 0.63, 0.31, 0.88) | rect(0.38, 0.5, 0.59, 0.66)
            | rect(0.38, 0.5, 0.81, 0.88) | disc(0.56, 0.28, 0.19)] = col
        img[disc(0.56, 0.28, 0.064)] = 0
    elif obj == O.EXTINGUISHER:
        img[rect(0.35, 0.65, 0.3, 0.9) | disc(0.5, 0.3, 0.15)] = col
        img[rect(0.45, 0.75, 0.12, 0.2)] = (60, 60, 60)  # nozzle
    elif obj == O.FIRE:
        flame = (v > 0.15 + 1.6 * np.abs(u - 0.5)) & (v < 0.9)
        img[flame] = (255, 90, 0)
        img[flame & (v > 0.5 + 1.2 * np.abs(u - 0.5))] = (255, 220, 0)
    elif obj == O.SURVIVOR:
        img[disc(0.5, 0.28, 0.14) | rect(0.3, 0.7, 0.45, 0.9)] = col  # head and body
    return img


def _agent_mask(u, v, direction):
    """A triangle pointing ``direction`` (drawn pointing right, then rotated)."""
    tri = (u >= 0.12) & (u <= 0.88) & (np.abs(v - 0.5) <= 0.38 * (0.88 - u) / 0.76)
    return np.rot90(tri, -direction)


def render_rgb(env, state, tile: int = 16) -> np.ndarray:
    """uint8[H * tile, W * tile, 3] picture of a state, with a thin grid line round each cell."""
    s = _np(state)
    u, v = _tile_masks(tile)
    cache = {}
    img = np.zeros((env.height * tile, env.width * tile, 3), np.float32)
    for y in range(env.height):
        for x in range(env.width):
            obj, colour, door, _ = (int(c) for c in s.grid[y, x])
            if (obj, colour, door) not in cache:
                cache[obj, colour, door] = _draw_object(u, v, obj, colour, door)
            img[y * tile:(y + 1) * tile, x * tile:(x + 1) * tile] = cache[obj, colour, door]
    x, y = (int(c) for c in s.pos)
    cell = img[y * tile:(y + 1) * tile, x * tile:(x + 1) * tile]
    cell[_agent_mask(u, v, int(s.dir))] = _RGB["red"]
    img[::tile] = img[:, ::tile] = (100, 100, 100)
    return img.astype(np.uint8)


def save_png(path, env, state, tile: int = 16) -> None:
    Image.fromarray(render_rgb(env, state, tile)).save(path)


def save_gif(path, env, states, tile: int = 16, fps: int = 5) -> None:
    """A GIF of a rollout: ``states`` is a GridState stacked on a leading time axis."""
    s = _np(states)
    frames = [Image.fromarray(render_rgb(env, jax.tree.map(lambda a: a[i], s), tile))
              for i in range(s.time.shape[0])]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=1000 // fps, loop=0)


def rollout(env, params, key, actions):
    """States [T + 1] of the episode that starts from ``reset(key)`` and takes ``actions`` with
    the auto-resetting ``step``, ready for :func:`save_gif`; one compile per env and length."""
    return _rollout(env, params, key, jnp.asarray(actions))


@functools.partial(jax.jit, static_argnums=0)
def _rollout(env, params, key, actions):
    key, reset_key = jax.random.split(key)
    _, first = env.reset(reset_key, params)

    def body(state, inp):
        k, a = inp
        state = env.step(k, state, a, params)[1]
        return state, state

    _, states = jax.lax.scan(body, first, (jax.random.split(key, len(actions)), actions))
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, states)

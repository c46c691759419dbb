"""Drawing TurtleBot states: a top-down picture, the ego-centric camera frame, both side by side,
PNG and GIF files, and text (a character map, the camera frame in terminal colours) for play.

The top-down view is drawn on the host with Pillow (no compile); the camera frame is the env's
own JAX ray cast (``TurtleBot.camera_image``), jitted once per env and batched over a rollout.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
from PIL import Image, ImageDraw

from . import core as C

_TOP_FLOOR = (235, 228, 215)  # lighter than the camera's floor, so the blocks stand out from above
_ROBOT = (40, 40, 40)
_FOV_LINE = 0.6  # metres of the field-of-view edges drawn from the robot
_WALL = 0.1      # metres of wall drawn round the arena
_ARROWS = "→↗↑↖←↙↓↘"


def _params(env, params):
    return env.default_params if params is None else params


def _np(state):
    return jax.tree.map(np.asarray, state)


def _unstack(states):
    """The states of a stacked (leading time axis) TurtleState, one by one, as numpy."""
    s = _np(states)
    return [jax.tree.map(lambda a: a[i], s) for i in range(s.time.shape[0])]


def top_down(env, state, params=None, scale: int = 100) -> np.ndarray:
    """uint8[S, S, 3]: the arena from above, y up, ``scale`` pixels a metre; walls round the
    edge, lava, lying keys (numbered), the goal, the robot with its heading and field of view,
    and the held key drawn on the robot."""
    params, s = _np(_params(env, params)), _np(state)
    margin = _WALL
    size = int(round((C.ARENA + 2 * margin) * scale))

    def px(x, y):
        return (x + margin) * scale, (C.ARENA + margin - y) * scale

    def rect(box, fill):
        (x0, y1), (x1, y0) = px(box[0], box[1]), px(box[2], box[3])
        draw.rectangle([x0, y0, x1, y1], fill=fill)

    img = Image.new("RGB", (size, size), tuple(int(c) for c in C.CLASS_COLOURS[C.WALL]))
    draw = ImageDraw.Draw(img)
    rect((0, 0, C.ARENA, C.ARENA), _TOP_FLOOR)
    colour = {k: tuple(int(c) for c in C.CLASS_COLOURS[k]) for k in range(len(C.CLASSES))}
    for box in params.lava:
        rect(box, colour[C.LAVA])
    rect(np.concatenate([s.goal - C.GOAL_HALF, s.goal + C.GOAL_HALF]), colour[C.GOAL])
    for k, centre in enumerate(s.keys):
        if int(s.carry) != k + 1:
            rect(np.concatenate([centre - C.KEY_HALF, centre + C.KEY_HALF]), colour[C.KEY])
            draw.text(px(*centre), str(k + 1), fill=_ROBOT, anchor="mm")
    x, y = s.pos
    for edge in (env.fov / 2, -env.fov / 2):
        a = s.heading + edge
        draw.line([px(x, y), px(x + _FOV_LINE * np.cos(a), y + _FOV_LINE * np.sin(a))],
                  fill=(120, 120, 120), width=1)
    (cx, cy), r = px(x, y), C.RADIUS * scale
    draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=_ROBOT)
    tip = px(x + C.RADIUS * np.cos(s.heading), y + C.RADIUS * np.sin(s.heading))
    draw.line([(cx, cy), tip], fill=(255, 255, 255), width=max(1, scale // 40))
    if int(s.carry):
        h = C.KEY_HALF * scale / 2
        draw.rectangle([cx - h, cy - h, cx + h, cy + h], fill=colour[C.KEY])
    return np.asarray(img)


@functools.partial(jax.jit, static_argnums=0)
def _camera(env, state, params):
    return env.camera_image(state, params)


@functools.partial(jax.jit, static_argnums=0)
def _camera_batch(env, states, params):
    return jax.vmap(env.camera_image, (0, None))(states, params)


def ego_frame(env, state, params=None) -> np.ndarray:
    """uint8[H, W, 3]: the camera frame of one state (one compile per env)."""
    return np.asarray(_camera(env, state, _params(env, params)))


def ego_frames(env, states, params=None) -> np.ndarray:
    """uint8[T, H, W, 3]: the camera frames of stacked states (one compile per env)."""
    return np.asarray(_camera_batch(env, states, _params(env, params)))


def upscale(image: np.ndarray, factor: int) -> np.ndarray:
    """Nearest-neighbour enlargement, so that the camera's few pixels stay visible as pixels."""
    return image.repeat(factor, axis=0).repeat(factor, axis=1)


def side_by_side(top: np.ndarray, ego: np.ndarray, gap: int = 8) -> np.ndarray:
    """The top-down view, then the camera frame enlarged to about its height and centred."""
    factor = max(1, top.shape[0] // ego.shape[0])
    big = upscale(ego, factor)
    height = max(top.shape[0], big.shape[0])
    out = np.zeros((height, top.shape[1] + gap + big.shape[1], 3), np.uint8)
    out[:top.shape[0], :top.shape[1]] = top
    y0 = (height - big.shape[0]) // 2
    out[y0:y0 + big.shape[0], top.shape[1] + gap:] = big
    return out


def frames(env, states, params=None, scale: int = 100) -> list[np.ndarray]:
    """One side-by-side picture per state of a stacked rollout."""
    egos = ego_frames(env, states, params)
    return [side_by_side(top_down(env, s, params, scale), e)
            for s, e in zip(_unstack(states), egos)]


def save_png(path, image: np.ndarray) -> None:
    Image.fromarray(image).save(path)


def save_gif(path, pictures, fps: int = 5) -> None:
    """An animated GIF of equally sized pictures, looping."""
    first, *rest = (Image.fromarray(p) for p in pictures)
    first.save(path, save_all=True, append_images=rest, duration=1000 // fps, loop=0)


def render_text(env, state, params=None, cell: float = 0.1) -> str:
    """The arena as characters (``cell`` m wide, twice that tall): ``#`` wall, ``~`` lava,
    ``1`` ``2`` keys, ``G`` goal, the robot as an arrow of its heading; then a status line."""
    params, s = _np(_params(env, params)), _np(state)
    cols, rows = int(round(C.ARENA / cell)), int(round(C.ARENA / (2 * cell)))
    xs = (np.arange(cols) + 0.5) * cell
    ys = C.ARENA - (np.arange(rows) + 0.5) * 2 * cell
    gx, gy = np.meshgrid(xs, ys)
    chars = np.full((rows, cols), ".")

    def paint(box, ch):  # every character cell that shares interior with the box
        eps = 1e-6
        inside = (gx - cell / 2 < box[2] - eps) & (gx + cell / 2 > box[0] + eps) \
            & (gy - cell < box[3] - eps) & (gy + cell > box[1] + eps)
        chars[inside] = ch

    for box in params.lava:
        paint(box, "~")
    paint(np.concatenate([s.goal - C.GOAL_HALF, s.goal + C.GOAL_HALF]), "G")
    for k, centre in enumerate(s.keys):
        if int(s.carry) != k + 1:
            paint(np.concatenate([centre - C.KEY_HALF, centre + C.KEY_HALF]), str(k + 1))
    col = min(cols - 1, int(s.pos[0] / cell))
    row = min(rows - 1, int((C.ARENA - s.pos[1]) / (2 * cell)))
    chars[row, col] = _ARROWS[int(np.round(s.heading / (np.pi / 4))) % 8]
    border = "#" * (cols + 2)
    lines = [border] + ["#" + "".join(r) + "#" for r in chars] + [border]
    held = f"key {int(s.carry)}" if int(s.carry) else "nothing"
    lines.append(f"t={int(s.time)} at ({s.pos[0]:.2f}, {s.pos[1]:.2f}) heading "
                 f"{np.degrees(s.heading):.1f} deg, holding {held}")
    return "\n".join(lines)


def ansi_image(image: np.ndarray) -> str:
    """An RGB image in 24-bit terminal colours, two pixel rows a text line (upper half block
    in the top pixel's colour on the bottom pixel's)."""
    if image.shape[0] % 2:
        image = np.concatenate([image, np.zeros_like(image[:1])])
    lines = []
    for top, bottom in zip(image[0::2], image[1::2]):
        cells = (f"\x1b[38;2;{a[0]};{a[1]};{a[2]}m\x1b[48;2;{b[0]};{b[1]};{b[2]}m\u2580"
                 for a, b in zip(top, bottom))
        lines.append("".join(cells) + "\x1b[0m")
    return "\n".join(lines)

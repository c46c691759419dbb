"""Arena geometry in JAX: a disc (the robot) against axis-aligned boxes, and ray casting.

The arena is the square [0, size]^2 inside walls of one height; everything else solid in it is
an axis-aligned box ``(xmin, ymin, xmax, ymax)`` standing on the floor with a height, so one
representation serves collisions, predicates, the lidar and the camera. A ray meets a box over
the interval where it lies inside both the x slab and the y slab (the slab method); for the
camera the z slab ``0 <= z <= height`` is a third slab, which makes the rendering an exact 3-D
ray cast of the boxes (front faces and tops alike), not a column approximation. A ray from
inside meets the walls exactly where it leaves the square, one division per axis. All functions
are branch-free array code, so ``jit`` and ``vmap`` take them whole.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

_TINY = 1e-9  # stands in for a zero direction component, so 1 / d stays finite
SKY = 1e6     # the distance given to a ray that meets nothing (beyond every surface)


def box_distance(p, boxes):
    """float[N]: distance from point ``p`` [2] to each box [N, 4] (0 inside)."""
    nearest = jnp.clip(p, boxes[:, :2], boxes[:, 2:])
    return jnp.sqrt(jnp.sum((p - nearest) ** 2, axis=-1))


def boxes_overlap(box, boxes):
    """bool[N]: whether ``box`` [4] and each of ``boxes`` [N, 4] share interior."""
    return (box[:2] < boxes[:, 2:]).all(-1) & (boxes[:, :2] < box[2:]).all(-1)


def square(centre, half):
    """The box [.., 4] of a square of half side ``half`` around ``centre`` [.., 2]."""
    return jnp.concatenate([centre - half, centre + half], axis=-1)


def bearing_error(p, heading, targets):
    """float[N]: |angle between the heading and the direction from ``p`` to each target|."""
    d = targets - p
    diff = jnp.arctan2(d[:, 1], d[:, 0]) - heading
    return jnp.abs(jnp.arctan2(jnp.sin(diff), jnp.cos(diff)))


def _directions(angles):
    """Unit vectors [R, 2] of ``angles``, with no exactly-zero component (1 / d stays finite)."""
    dirs = jnp.stack([jnp.cos(angles), jnp.sin(angles)], -1)
    return jnp.where(jnp.abs(dirs) < _TINY, jnp.where(dirs < 0, -_TINY, _TINY), dirs)


def ray_intervals(origin, angles, boxes):
    """(t_in, t_out) float[R, N]: where each ray (``angles`` [R] from ``origin`` [2]) enters
    and leaves each box, in metres of horizontal travel; a miss has t_in > t_out."""
    inv = 1.0 / _directions(angles)[:, None, :]
    t1 = (boxes[None, :, :2] - origin) * inv
    t2 = (boxes[None, :, 2:] - origin) * inv
    return jnp.minimum(t1, t2).max(-1), jnp.maximum(t1, t2).min(-1)


def wall_distance(origin, angles, size):
    """float[R]: where each ray from ``origin`` inside the square [0, size]^2 leaves it."""
    d = _directions(angles)
    return jnp.where(d > 0, (size - origin) / d, -origin / d).min(-1)


def _nearest(t, valid, best, index):
    """Running (minimum, argmin) over the leading candidate axis of ``t`` [N, ...] where
    ``valid``, starting from ``best`` / ``index``. An unrolled loop of elementwise ``where``
    fuses into one pass over the pixels; a reduction over a short minor axis is slower on
    XLA's CPU backend."""
    for n in range(t.shape[0]):
        closer = valid[n] & (t[n] < best)
        best, index = jnp.where(closer, t[n], best), jnp.where(closer, n, index)
    return best, index


def lidar(origin, angles, size, boxes, active):
    """(depth float[R], index int[R]): distance to the first thing along each ray, heights
    ignored (a planar scanner), and what it is: i < N box i, N the wall."""
    t_in, t_out = ray_intervals(origin, angles, boxes)
    t_in = jnp.maximum(t_in, 0.0)
    walls = wall_distance(origin, angles, size)
    return _nearest(t_in.T, active[:, None] & (t_in <= t_out).T, walls,
                    jnp.full(angles.shape, boxes.shape[0], jnp.int32))


@dataclass(frozen=True, eq=False)
class Camera:
    """The static ray geometry of a pinhole camera with square pixels, ``eye_height`` above the
    floor: per column the angle off the optical axis (``offsets`` float[W], positive to the
    left, column 0 leftmost), per pixel the slope dz / d(horizontal travel) of its ray
    (``slope`` float[H, W], positive up, row 0 at the top). Columns are spaced evenly on the
    image plane, not in angle, so straight walls stay straight. numpy arrays: everything that
    depends on them alone is a constant of the compiled program."""

    offsets: np.ndarray
    slope: np.ndarray
    eye_height: float

    @classmethod
    def pinhole(cls, height: int, width: int, fov: float, eye_height: float) -> "Camera":
        u = np.tan(fov / 2) * (1 - 2 * (np.arange(width) + 0.5) / width)
        v = np.tan(fov / 2) * height / width * (1 - 2 * (np.arange(height) + 0.5) / height)
        slope = v[:, None] / np.sqrt(1 + u[None, :] ** 2)
        slope = np.where(np.abs(slope) < 1e-6, 1e-6, slope)  # a ray exactly level: barely up
        return cls(np.arctan(u).astype(np.float32), slope.astype(np.float32), float(eye_height))

    def hits(self, origin, heading, size, wall_height, boxes, heights, active):
        """(t float[H, W], index int[H, W]) of the first surface each pixel's ray meets: index
        i < N is box i, N the wall, N + 1 the floor, N + 2 nothing (sky, t = ``SKY``); t is
        horizontal distance. ``heights`` [N] is numpy, like the camera's geometry."""
        n = boxes.shape[0]
        angles = heading + self.offsets
        t_in, t_out = ray_intervals(origin, angles, boxes)  # [W, N]
        enter = jnp.concatenate([t_in.T, wall_distance(origin, angles, size)[None]])  # [N+1, W]
        leave = jnp.concatenate([t_out.T, jnp.full((1, len(self.offsets)), SKY)])
        z_floor = -self.eye_height / self.slope  # [H, W]: where each ray is at z = 0 ...
        tops = np.append(np.asarray(heights, np.float32), wall_height)[:, None, None]
        z_top = (tops - self.eye_height) / self.slope  # [N+1, H, W]: ... and at each height
        lo = jnp.maximum(jnp.maximum(enter, 0.0)[:, None, :], np.minimum(z_floor, z_top))
        hi = jnp.minimum(leave[:, None, :], np.maximum(z_floor, z_top))
        valid = jnp.append(active, True)[:, None, None] & (lo <= hi)
        floor = np.where(self.slope < 0, z_floor, SKY).astype(np.float32)
        start = np.where(self.slope < 0, n + 1, n + 2).astype(np.int32)
        return _nearest(lo, valid, jnp.asarray(floor), jnp.asarray(start))


def shade(colours, t, index, falloff):
    """uint8[H, W, 3]: each pixel the colour of what it sees (``colours`` [N + 3, 3]: boxes,
    wall, floor, sky), dimmed with distance as 1 / (1 + falloff * t) so that depth shows; the
    sky is not dimmed."""
    light = jnp.where(t >= SKY, 1.0, 1.0 / (1.0 + falloff * jnp.minimum(t, SKY)))
    rgb = jnp.take(colours, index, axis=0, mode="clip")  # clip: no bounds masks (1.7x on CPU)
    return jnp.round(rgb * light[..., None]).astype(jnp.uint8)

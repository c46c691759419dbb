"""Frames of Panda push states through MuJoCo's offscreen renderer, and GIFs of them.

Host-side: each state's qpos goes into a plain ``mujoco.MjData`` and the target sites are moved
to the state's goals before drawing, so rendering never touches the jitted code. MuJoCo picks its
OpenGL backend from ``MUJOCO_GL`` when it is first imported: ``egl`` on a GPU machine, ``osmesa``
(software, the ``libosmesa6`` package) on a CPU, which is what the CLI sets when the variable is
unset. Without a working backend, :class:`RenderUnavailable` says so in one sentence.
"""

from __future__ import annotations

import copy
import os

import jax
import mujoco
import numpy as np
from PIL import Image

from .model import TARGET_SITES


class RenderUnavailable(RuntimeError):
    """No OpenGL context could be made for MuJoCo's offscreen renderer."""


def _renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # the backends fail in backend-specific ways
        backend = os.environ.get("MUJOCO_GL", "") or "unset"
        raise RenderUnavailable(
            f"MuJoCo's offscreen renderer found no OpenGL backend (MUJOCO_GL={backend}: "
            f"{type(e).__name__}); set MUJOCO_GL=egl on a GPU machine, or install OSMesa "
            f"(apt-get install libosmesa6) and set MUJOCO_GL=osmesa on a CPU one.") from e


def render_frames(env, states, height: int = 240, width: int = 320,
                  camera: str = "overview") -> list[np.ndarray]:
    """uint8[H, W, 3] images of ``states``, a PandaState stacked on a leading time axis."""
    states = jax.tree.map(np.asarray, states)
    model = copy.deepcopy(env.mj_model)  # its target sites move; the env's stay
    data = mujoco.MjData(model)
    sites = [model.site(name).id for name in TARGET_SITES]
    renderer = _renderer(model, height, width)
    frames = []
    try:
        for qpos, goals in zip(states.qpos, states.goals):
            data.qpos[:] = qpos
            model.site_pos[sites, :2] = goals[:, :2]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames


def save_gif(path, frames, fps: int = 25) -> None:
    """An animated GIF of ``frames`` (uint8[H, W, 3] each), looping."""
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // fps, loop=0)

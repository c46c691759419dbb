"""Panda push on MuJoCo MJX: a 7-DoF arm pushes two cubes to their targets (the paper's third
domain). Needs the ``mjx`` extra (mujoco, mujoco-mjx).

``make() -> (env, params)``; the engine (:mod:`.core`) follows gymnax's ``Environment`` API like
the gridworld; :mod:`.ik` is the damped least-squares controller, :mod:`.model` reads the MJCF
(envs/assets/panda_push.xml), :mod:`.scripted` a hand-written pushing policy, :mod:`.cphysics`
the same controller on plain C MuJoCo physics (tests, fast CPU checks), :mod:`.render`
draws frames and GIFs through MuJoCo's renderer, and ``python -m lsts_jax.envs.panda --gif
out.gif`` plays an episode. docs/PANDA.md has the whole picture.

The names below load on first use (PEP 562): importing the package does not import MuJoCo, whose
OpenGL backend is fixed by ``MUJOCO_GL`` at its first import, so the CLI can still choose one.
"""

import importlib

_EXPORTS = {
    "core": ("ACHIEVED_GOAL", "DESIRED_GOAL", "EEFrame", "OBS", "OBS_DIM", "PREDICATES",
             "PandaParams", "PandaPush", "PandaState", "control", "goal_distance", "make"),
    "ik": ("IKGains",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)  # noqa: PLE0605 (the names above, one place)


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)

"""What Panda push's task is, apart from the arm: sizes, the table region, the reset layout, the
commanded displacement, the predicates' geometry, and the gymnax plumbing of a push environment
(`PushEnvironment`).

Plain ``jax.numpy`` without MuJoCo, so that the planar surrogate (envs/planar_push: the same
task with a point pusher, no arm and no physics engine) shares every number and rule here with
the MJX environment (:mod:`.core`) instead of copying them. Functions work on points in the
plane (x, y) or in space (x, y, z); the pushing direction is always horizontal.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import environment, spaces

# start keyframes (the environment's ``start``, envs/assets/panda_push.xml): the end effector
# at the same x, y and orientation, at these heights (m) above the table
STARTS = {"home": 0.33, "low": 0.10, "push": 0.02}
# who moves the fingers: the action's a[3] (the paper's binary gripper action), or nobody, the
# gripper blocked closed from the reset on
GRIPPERS = ("action", "closed")
PREDICATES = ("p1", "p2", "near1", "near2")   # the label order of push_label_values
CUBE_HALF = 0.02            # cube half size (m): resting cubes' centres are this high
MAX_DISPLACEMENT = 0.05     # end-effector displacement per control step (m)
GOAL_RADIUS = 0.05          # p_i: cube i within this distance of goal i
NEAR_RADIUS = 0.05          # near_i: end effector within this distance of the pushing spot
BEHIND = 0.05               # the pushing spot's distance behind the cube centre
REGION_LOW = np.array([0.4, -0.2])   # where cubes and goals are drawn (x, y)
REGION_HIGH = np.array([0.7, 0.2])
MIN_GAP = 0.08              # cubes and goals pairwise at least this far apart at reset
LAYOUT_TRIES = 16           # candidate layouts per block; a reset draws LAYOUT_BLOCKS blocks
LAYOUT_BLOCKS = 4
CLEAR_BELOW = 2 * CUBE_HALF + 0.02  # a start below a cube's top plus this can meet a cube ...
CLEARANCE = 0.08            # ... so its reset keeps cube centres this far (x, y) from the fingers
WORKSPACE_LOW = np.array([0.25, -0.4, 0.015])  # box the end-effector target is clipped to
WORKSPACE_HIGH = np.array([0.8, 0.4, 0.4])


class PushEnvironment(environment.Environment):
    """What both push environments share apart from their bodies: equality by configuration
    (gymnax jits with ``self`` static, so equal environments share one compile), an action in
    Box(-1, 1) of ``num_actions``, an unbounded observation of ``obs_dim`` floats, and params
    of ``params_class`` holding the time limit ``self.max_steps``, positions of ``space_dims``
    coordinates. Subclasses set those four class attributes and ``_key()`` (their
    configuration).

    With ``spots`` on, the observation ends with both pushing spots (:func:`pushing_spots`,
    ``2 x space_dims`` floats after the class's ``obs_dim``): the desired goals of ``near1``
    and ``near2`` written out, so that hindsight relabelling can replace them by an achieved
    end-effector position (lsts_jax/domains/panda.py, `push_goals`). Off, the vector is the
    class's, as before the option existed."""

    num_actions: int
    obs_dim: int
    params_class: type
    space_dims: int
    spots: bool = False

    def _set_spots(self, spots, who: str):
        """Set ``spots`` from a constructor argument, refusing anything but a boolean (a
        --domain-options value such as ``spots=maybe`` would otherwise read as true)."""
        if not isinstance(spots, (bool, np.bool_)):
            raise ValueError(f"{who}: spots must be true or false, got {spots!r}")
        self.spots = bool(spots)

    def with_spots(self, obs: jax.Array, cubes: jax.Array, goals: jax.Array) -> jax.Array:
        """`obs` (float32[obs_dim]) with both pushing spots appended where ``spots`` is on."""
        if not self.spots:
            return obs
        return jnp.concatenate([obs, pushing_spots(cubes, goals).ravel().astype(obs.dtype)])

    @property
    def observation_dim(self) -> int:
        """The length of this environment's observation vector (``spots`` included)."""
        return self.obs_dim + (2 * self.space_dims if self.spots else 0)

    def _key(self):
        raise NotImplementedError

    def __eq__(self, other):
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    @property
    def default_params(self):
        return self.params_class(max_steps_in_episode=self.max_steps)

    def action_space(self, params=None) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self.num_actions,), jnp.float32)

    def observation_space(self, params=None) -> spaces.Box:
        return spaces.Box(-jnp.inf, jnp.inf, (self.observation_dim,), jnp.float32)


def displacement(action: jax.Array) -> jax.Array:
    """The commanded end-effector displacement of a control step: the action's position part
    (float[2] or [3] in [-1, 1]) times MAX_DISPLACEMENT, shrunk to a norm of at most that."""
    return MAX_DISPLACEMENT * action / jnp.maximum(1.0, jnp.linalg.norm(action))


def pushing_spots(cubes: jax.Array, goals: jax.Array) -> jax.Array:
    """float[..., D]: the pushing spot of each cube (centres and goals float[..., D], D = 2 or
    3): BEHIND its centre on the horizontal line from its goal through it, at the centre's
    height, where the fingers touch the cube's far side from the goal."""
    line = goals - cubes
    if line.shape[-1] == 3:
        line = line.at[..., 2].set(0.0)
    direction = line / jnp.maximum(jnp.linalg.norm(line, axis=-1, keepdims=True), 1e-6)
    return cubes - BEHIND * direction


def push_label_values(cubes: jax.Array, goals: jax.Array, ee: jax.Array) -> jax.Array:
    """float32[4]: radius minus distance for ``p1, p2, near1, near2`` (metres, > 0 exactly when
    the predicate holds) from the cubes' centres and goals [2, D] and the end effector [D];
    ``near_i`` measures to cube i's pushing spot (:func:`pushing_spots`)."""
    spot = pushing_spots(cubes, goals)
    reached = GOAL_RADIUS - jnp.linalg.norm(goals - cubes, axis=-1)
    near = NEAR_RADIUS - jnp.linalg.norm(ee - spot, axis=-1)
    return jnp.concatenate([reached, near]).astype(jnp.float32)


def draw_layout(key, ee_xy, clearance: float):
    """(cubes[2, 2], goals[2, 2]) uniform in the region, pairwise >= MIN_GAP apart and the
    cubes >= ``clearance`` from ``ee_xy``: the first valid one of LAYOUT_BLOCKS x LAYOUT_TRIES
    candidates. A candidate is valid with probability 0.40 (0.29 with the clearance; measured
    over 2e5 draws), so all 64 fail with probability under 1e-9; 16 alone failed once in 3,700
    resets. The first block is the key's own 16-candidate draw, the reset of earlier versions,
    so a layout they drew validly is drawn again; a clearance of 0 rejects nothing."""
    blocks = [key] + [jax.random.fold_in(key, b) for b in range(1, LAYOUT_BLOCKS)]
    points = jnp.concatenate([jax.random.uniform(k, (LAYOUT_TRIES, 4, 2), minval=REGION_LOW,
                                                 maxval=REGION_HIGH) for k in blocks])
    gaps = jnp.linalg.norm(points[:, :, None] - points[:, None], axis=-1)
    clear = jnp.linalg.norm(points[:, :2] - jnp.asarray(ee_xy, jnp.float32), axis=-1)
    ok = (gaps + jnp.eye(4) * MIN_GAP >= MIN_GAP).all((1, 2)) & (clear >= clearance).all(1)
    chosen = points[jnp.argmax(ok)]
    return chosen[:2], chosen[2:]

"""The TurtleBot arena: a gymnax ``Environment`` with a continuous pose and a ray-cast camera.

API, as ``lsts_jax.envs.gridworld``: ``TurtleBot`` subclasses gymnax 1.0's ``Environment`` and
inherits its jitted, auto-resetting ``step`` (six outputs) and ``reset``; ``step_env`` returns
``(obs, state, reward, terminated, info)`` and never resets, so the task layer can run sub-task
episodes and restart from stored states. The reward is always 0 (rewards belong to the task
layer); ``terminated`` is touching the lava; ``truncated`` (gymnax's) is the time limit;
``info["labels"]`` carries the labels of the state reached, before any auto-reset.

World (metres, x right, y up, heading counter-clockwise from +x). A 3 x 3 arena walled on all
sides; a lava wall (red, low) across the centre, y in [1.45, 1.55], with two gaps; two keys
(yellow 0.15 m cubes) and a goal (a grey 0.3 m block), each placed uniformly at reset inside its
region of ``TurtleParams``, as is the robot (a disc of radius 0.1) with a uniform heading. The
default regions put the robot behind the lava's middle segment, key 1 near it on the same side,
and key 2 and the goal across the lava, so key 1 is the easy key and key 2 the hard one.

Mechanics. forward / backward move 0.1 m along the heading, left / right rotate by pi / 8. A
move into a wall, a key lying in the arena or the goal stops at the last of four equal sub-steps
that is free, so the robot closes in to within 2.5 cm of contact and never tunnels; the lava does
not stop motion (touching it ends the episode). pickup takes the nearest key "in reach": its box
within 0.15 m of the robot's rim and its centre within pi / 6 of the heading; the hands hold one
key. drop puts the held key on the floor just in front, if that spot is clear of walls, blocks
and lava. Any other action index is a no-op that still spends a step.

State and params are flax struct dataclasses of arrays, so batches stack, index and go back into
``step_env``; the static options (observation kind and size, field of view, the inventory
vector) live on the env, and envs with equal options compare equal so they share compiles.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnax.environments import environment, spaces

from . import geometry as G

ARENA = 3.0
RADIUS = 0.1            # robot disc
STEP = 0.1              # forward / backward
TURN = np.pi / 8        # left / right
SUBSTEPS = 4            # collision checks per move: stops within STEP / SUBSTEPS of contact
REACH = 0.15            # pick-up and goal: box within this of the robot's rim ...
FACING = np.pi / 6      # ... and its centre within this angle of the heading
KEY_HALF, GOAL_HALF = 0.075, 0.15
DROP_DISTANCE = RADIUS + KEY_HALF * np.sqrt(2) + 0.01  # clears the robot at any heading
EYE_HEIGHT = 0.15       # camera above the floor
FALLOFF = 0.25          # shading: brightness 1 / (1 + FALLOFF * distance)
MAX_RANGE = float(np.hypot(ARENA, ARENA))  # no ray inside the arena travels farther

ACTIONS = ("forward", "backward", "left", "right", "pickup", "drop")
FORWARD, BACKWARD, LEFT, RIGHT, PICKUP, DROP = range(len(ACTIONS))
PREDICATES = ("key1", "key2", "goal", "lava")
OBSERVATIONS = ("image", "depth")

# What a ray can meet, with its colour and height; the floor and sky are colours only.
CLASSES = ("wall", "lava", "key", "goal")
WALL, LAVA, KEY, GOAL = range(len(CLASSES))
CLASS_COLOURS = np.array([(90, 140, 220), (220, 40, 30), (245, 205, 30), (150, 150, 150)],
                         np.float32)
CLASS_HEIGHTS = np.array([0.5, 0.05, 0.15, 0.3], np.float32)
FLOOR_COLOUR, SKY_COLOUR = (110, 90, 70), (20, 20, 35)


@struct.dataclass
class TurtleState(environment.EnvState):
    """time: int32 steps taken; pos: float32[2] robot centre (x, y); heading: float32 radians
    in [0, 2 pi); keys: float32[2, 2] key centres (where a key lies; unused while held); goal:
    float32[2] goal centre; carry: int32 0 hands free, k holding key k (1 or 2)."""

    pos: jax.Array
    heading: jax.Array
    keys: jax.Array
    goal: jax.Array
    carry: jax.Array


@struct.dataclass
class TurtleParams:
    """Where a reset places things: each region a box (xmin, ymin, xmax, ymax) for the centre;
    ``lava`` the lava wall's segments as boxes [L, 4]; the time limit."""

    start_region: jax.Array
    key_regions: jax.Array
    goal_region: jax.Array
    lava: jax.Array
    max_steps_in_episode: int = 500


def default_params() -> TurtleParams:
    """The default layout: robot start behind the lava's middle segment, key 1 to its left on
    the same side, key 2 and the goal across the lava; gaps x in [0.6, 1.2] and [1.8, 2.4]."""
    return TurtleParams(
        start_region=jnp.array([1.2, 0.3, 1.8, 0.9]),
        key_regions=jnp.array([[0.3, 0.3, 0.9, 1.1], [2.1, 1.9, 2.7, 2.7]]),
        goal_region=jnp.array([0.4, 2.3, 1.4, 2.7]),
        lava=jnp.array([[0.0, 1.45, 0.6, 1.55], [1.2, 1.45, 1.8, 1.55], [2.4, 1.45, 3.0, 1.55]]))


def _uniform(key, region):
    """A point drawn uniformly in each box of ``region`` [..., 4]."""
    u = jax.random.uniform(key, region.shape[:-1] + (2,))
    return region[..., :2] + u * (region[..., 2:] - region[..., :2])


def _heading_vec(heading):
    return jnp.stack([jnp.cos(heading), jnp.sin(heading)])


def in_reach(pos, heading, boxes):
    """bool[N]: each box close to the robot's rim and in front of it (pick-up, ``goal``)."""
    near = G.box_distance(pos, boxes) - RADIUS <= REACH
    centres = (boxes[:, :2] + boxes[:, 2:]) / 2
    return near & (G.bearing_error(pos, heading, centres) <= FACING)


def solids(state: TurtleState):
    """(boxes [3, 4], active bool[3]): what stops the robot besides the walls, the two keys
    (active while lying in the arena) and the goal."""
    boxes = jnp.concatenate([G.square(state.keys, KEY_HALF), G.square(state.goal, GOAL_HALF)[None]])
    active = jnp.stack([state.carry != 1, state.carry != 2, jnp.bool_(True)])
    return boxes, active


def scene(state: TurtleState, params: TurtleParams):
    """(boxes [N, 4], active bool[N], classes int[N]) of every box a ray can meet besides the
    walls: the lava segments, the keys and the goal."""
    boxes, active = solids(state)
    n_lava = params.lava.shape[0]
    classes = np.array([LAVA] * n_lava + [KEY, KEY, GOAL], np.int32)
    every = jnp.concatenate([params.lava, boxes])
    return every, jnp.concatenate([jnp.ones(n_lava, bool), active]), classes


class TurtleBot(environment.Environment):
    """The arena with an ego-centric observation: ``observation="image"`` a ``height`` x
    ``width`` RGB camera image (uint8, horizontal field of view ``fov``), or ``"depth"`` a
    planar scan along the same ``width`` column rays (metres and the class of what each ray
    meets); ``inventory`` adds the held key as a one-hot vector (nothing, key 1, key 2)."""

    def __init__(self, observation: str = "image", height: int = 16, width: int = 32,
                 fov: float = np.pi / 2, inventory: bool = True):
        super().__init__()
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        if height < 1 or width < 1:
            raise ValueError(f"the image needs a positive size, got {height} x {width}")
        if not 0 < fov < np.pi:
            raise ValueError(f"fov must lie in (0, pi) radians, got {fov}")
        self.observation, self.inventory = observation, bool(inventory)
        self.height, self.width, self.fov = int(height), int(width), float(fov)
        self.camera = G.Camera.pinhole(self.height, self.width, self.fov, EYE_HEIGHT)
        self.predicate_names = PREDICATES
        self.actions = ACTIONS

    # Equal options compile to identical code: equality by value lets gymnax's jit (static
    # ``self``) share one compile between envs made separately.
    def _key(self):
        return self.observation, self.height, self.width, self.fov, self.inventory

    def __eq__(self, other):
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    @property
    def name(self) -> str:
        return "TurtleBot"

    @property
    def num_actions(self) -> int:
        return len(ACTIONS)

    @property
    def default_params(self) -> TurtleParams:
        return default_params()

    def action_space(self, params: TurtleParams | None = None) -> spaces.Discrete:
        return spaces.Discrete(self.num_actions)

    def observation_space(self, params: TurtleParams | None = None) -> spaces.Dict:
        if self.observation == "image":
            obs = {"image": spaces.Box(0, 255, (self.height, self.width, 3), jnp.uint8)}
        else:
            obs = {"depth": spaces.Box(0, MAX_RANGE, (self.width,), jnp.float32),
                   "hit": spaces.Box(0, len(CLASSES) - 1, (self.width,), jnp.uint8)}
        if self.inventory:
            obs["inventory"] = spaces.Box(0, 1, (3,), jnp.float32)
        return spaces.Dict(obs)

    # ------------------------------------------------------------------ dynamics
    def reset_env(self, key: jax.Array, params: TurtleParams):
        k_pos, k_head, k_keys, k_goal = jax.random.split(key, 4)
        state = TurtleState(
            time=jnp.int32(0), pos=_uniform(k_pos, params.start_region),
            heading=jax.random.uniform(k_head, (), maxval=2 * np.pi),
            keys=_uniform(k_keys, params.key_regions), goal=_uniform(k_goal, params.goal_region),
            carry=jnp.int32(0))
        return self.get_obs(state, params), state

    def step_env(self, key: jax.Array, state: TurtleState, action, params: TurtleParams):
        """One transition without auto-reset: ``(obs, state, reward, terminated, info)``."""
        action = jnp.asarray(action)
        state = self._move(state, action)
        state = self._pickup(state, action)
        state = self._drop(state, action, params)
        state = state.replace(time=state.time + 1)
        labels = self.labels(state, params)
        obs = self.get_obs(state, params)
        return obs, state, jnp.float32(0.0), labels[PREDICATES.index("lava")], {"labels": labels}

    @staticmethod
    def _blocked(state: TurtleState, pos):
        """Whether the robot at ``pos`` would overlap a wall, a lying key or the goal."""
        boxes, active = solids(state)
        outside = (pos < RADIUS).any() | (pos > ARENA - RADIUS).any()
        return outside | (active & (G.box_distance(pos, boxes) < RADIUS)).any()

    def _move(self, state: TurtleState, action) -> TurtleState:
        turn = (action == LEFT).astype(jnp.float32) - (action == RIGHT).astype(jnp.float32)
        length = STEP * ((action == FORWARD).astype(jnp.float32)
                         - (action == BACKWARD).astype(jnp.float32))
        delta = length * _heading_vec(state.heading)
        fractions = jnp.arange(1, SUBSTEPS + 1, dtype=jnp.float32) / SUBSTEPS
        free = jax.vmap(lambda f: ~self._blocked(state, state.pos + f * delta))(fractions)
        done = jnp.cumprod(free.astype(jnp.int32)).sum()  # free sub-steps before the first blocked
        return state.replace(pos=state.pos + delta * done / SUBSTEPS,
                             heading=jnp.mod(state.heading + TURN * turn, 2 * np.pi))

    @staticmethod
    def _pickup(state: TurtleState, action) -> TurtleState:
        boxes = G.square(state.keys, KEY_HALF)
        lying = state.carry != jnp.array([1, 2])
        reach = in_reach(state.pos, state.heading, boxes) & lying
        nearest = jnp.where(reach, G.box_distance(state.pos, boxes), jnp.inf).argmin()
        take = (action == PICKUP) & (state.carry == 0) & reach.any()
        return state.replace(carry=jnp.where(take, nearest + 1, state.carry).astype(jnp.int32))

    @staticmethod
    def _drop(state: TurtleState, action, params: TurtleParams) -> TurtleState:
        spot = state.pos + DROP_DISTANCE * _heading_vec(state.heading)
        box = G.square(spot, KEY_HALF)
        boxes, active = solids(state)  # the held key is inactive
        inside = (box[:2] >= 0).all() & (box[2:] <= ARENA).all()
        clear = inside & ~(active & G.boxes_overlap(box, boxes)).any() \
            & ~G.boxes_overlap(box, params.lava).any()
        ok = (action == DROP) & (state.carry > 0) & clear
        keys = jnp.where(ok, state.keys.at[state.carry - 1].set(spot), state.keys)
        return state.replace(keys=keys, carry=jnp.where(ok, 0, state.carry).astype(jnp.int32))

    # ------------------------------------------------------------------ observation, labels
    def camera_image(self, state: TurtleState, params: TurtleParams | None = None) -> jax.Array:
        """uint8[H, W, 3]: the ego-centric camera frame, whatever the observation kind (the
        renderer shows it beside the top-down view)."""
        params = self.default_params if params is None else params
        boxes, active, classes = scene(state, params)
        t, index = self.camera.hits(state.pos, state.heading, ARENA, CLASS_HEIGHTS[WALL], boxes,
                                    CLASS_HEIGHTS[classes], active)
        colours = np.concatenate([CLASS_COLOURS[np.append(classes, WALL)],
                                  [FLOOR_COLOUR, SKY_COLOUR]])
        return G.shade(jnp.asarray(colours, jnp.float32), t, index, FALLOFF)

    def depth_scan(self, state: TurtleState, params: TurtleParams | None = None):
        """(depth float32[W] metres, class uint8[W]) along the camera's column rays."""
        params = self.default_params if params is None else params
        boxes, active, classes = scene(state, params)
        depth, index = G.lidar(state.pos, state.heading + self.camera.offsets, ARENA, boxes,
                               active)
        return depth, jnp.asarray(np.append(classes, WALL), jnp.uint8)[index]

    def get_obs(self, state: TurtleState, params: TurtleParams | None = None, key=None) -> dict:
        """``image`` uint8[H, W, 3], or ``depth`` float32[W] and ``hit`` uint8[W] (a class of
        ``CLASSES``); with ``inventory``, float32[3] one-hot of (nothing, key 1, key 2)."""
        if self.observation == "image":
            obs = {"image": self.camera_image(state, params)}
        else:
            depth, hit = self.depth_scan(state, params)
            obs = {"depth": depth, "hit": hit}
        if self.inventory:
            obs["inventory"] = jax.nn.one_hot(state.carry, 3)
        return obs

    def labels(self, state: TurtleState, params: TurtleParams | None = None) -> jax.Array:
        """bool[4] in ``PREDICATES`` order: holding key 1, holding key 2, the goal block in
        reach and in front, touching the lava."""
        params = self.default_params if params is None else params
        goal = in_reach(state.pos, state.heading, G.square(state.goal, GOAL_HALF)[None])[0]
        lava = (G.box_distance(state.pos, params.lava) <= RADIUS).any()
        return jnp.stack([state.carry == 1, state.carry == 2, goal, lava])


def make(observation: str = "image", height: int = 16, width: int = 32, fov: float = np.pi / 2,
         inventory: bool = True, max_steps: int | None = None):
    """(env, params) with the default layout; ``max_steps`` overrides the 500-step limit."""
    env = TurtleBot(observation, height, width, fov, inventory)
    params = env.default_params
    if max_steps is not None:
        params = params.replace(max_steps_in_episode=max_steps)
    return env, params

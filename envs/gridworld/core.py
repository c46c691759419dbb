"""The gridworld engine: a gymnax ``Environment`` whose state is a few small integer arrays.

API. ``GridWorld`` subclasses gymnax 1.0's ``Environment``. In the installed gymnax (1.0.1),
``Environment.step(key, state, action, params)`` returns six values ``(obs, state, reward,
terminated, truncated, info)``: it calls our ``step_env`` (which returns ``(obs, state, reward,
terminated, info)``), sets ``truncated = state.time >= params.max_steps_in_episode`` through
``is_truncated``, and auto-resets when either flag is set, keeping the pre-reset observation in
``info["final_observation"]``. We inherit that ``step`` and ``reset`` as they are. ``step_env``
is public and never resets: the task layer and DiRL-style restarts from stored states use it.

Episode semantics. ``terminated`` is true after stepping onto lava, or when a predicate the map
declares ``terminal`` holds (NineRooms declares none: reaching the goal is success only in the
task layer, so the engine keeps going). ``truncated`` is the time limit (100 steps for
NineRooms). The engine's reward is always 0: sub-task rewards belong to the task layer.
``info["labels"]`` carries ``labels`` of the state just reached (before any auto-reset), so a
caller of ``step`` sees the labels of a terminal state too.

Mechanics (minigrid's). left/right turn; forward enters empty, floor, goal, lava or an open door;
pickup takes a key or an extinguisher in front into empty hands (on a ``pickup swap`` map, full
hands swap the held item for it); drop puts the carried item onto an empty cell in front; toggle
opens a locked door only while carrying a key of the door's colour, and swaps closed/open
otherwise; spray (carrying an extinguisher) removes a fire in front; save removes a survivor in
front, but only once no fire is left anywhere on the map. Anything else, including an action
index outside the enabled set, is a no-op that still spends a time step.

Resets. The start direction is drawn from the reset key when the map asks for a random one; a
map that marks random start cells (:mod:`.maps`) moves each marked object to one of its cells,
drawn from a key folded from the same reset key, so maps without marks reset exactly as before.

State and params are flax struct dataclasses of arrays only, so a batch of them stacks with
``jax.tree.map(jnp.stack, ...)``, indexes back with ``jax.tree.map(lambda x: x[i], ...)`` and
can be stored and handed back to ``step_env``. Everything static (shape, names, predicates,
enabled actions, view size) lives on the ``GridWorld`` instance, built from a parsed map.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnax.environments import environment, spaces

from . import objects as O
from .maps import MAPS, MapError, MapSpec, parse_map


@struct.dataclass
class GridState(environment.EnvState):
    """time: int32 steps taken; grid: uint8[H, W, 4] cells as (object, colour, state, name id);
    pos: int32[2] (x, y); dir: int32 0..3 (right, down, left, up); carry: uint8[3] the held
    item as (object, colour, name id), object EMPTY when the hands are free."""

    grid: jax.Array
    pos: jax.Array
    dir: jax.Array
    carry: jax.Array


@struct.dataclass
class GridParams:
    """What a reset starts from: the map's initial grid, start position, start direction (-1
    draws one uniformly at every reset), the carried item, and the time limit."""

    grid: jax.Array
    start_pos: jax.Array
    start_dir: jax.Array
    start_carry: jax.Array
    max_steps_in_episode: int = 100


class GridWorld(environment.Environment):
    """A gridworld built from a :class:`MapSpec`; ``view_size`` k > 0 gives an egocentric k x k
    observation (minigrid's: the agent at the bottom centre facing up, cells outside the map
    seen as walls, no occlusion) instead of the whole grid."""

    def __init__(self, spec: MapSpec, view_size: int = 0):
        super().__init__()
        if view_size and (view_size < 3 or view_size % 2 == 0):
            raise ValueError(f"view_size must be 0 (whole grid) or odd and >= 3, got {view_size}")
        self.spec, self.view_size = spec, view_size
        self.height, self.width = spec.grid.shape[:2]
        self.names = spec.names
        self.predicates = spec.predicates
        self.predicate_names = tuple(p[0] for p in spec.predicates)
        self.terminal = tuple(self.predicate_names.index(t) for t in spec.terminal)
        self.actions = spec.actions
        # Action index -> global action id; one extra slot maps invalid indices to a no-op.
        self._action_ids = np.array([O.ACTIONS.index(a) for a in spec.actions] + [O.NOOP],
                                    dtype=np.int32)

    # Envs of the same map and view compile to identical code: equality by value lets
    # gymnax's jit (static ``self``) share one compile between envs made separately. The
    # whole map counts, because ``step(..., params=None)`` bakes ``default_params`` in.
    def __eq__(self, other):
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    def _key(self):
        s = self.spec
        return (self._static(s), s.grid.tobytes(), s.start_pos, s.start_dir, s.start_carry,
                s.max_steps, self.view_size)

    @property
    def name(self) -> str:
        return "GridWorld"

    @property
    def num_actions(self) -> int:
        return len(self.actions)

    @property
    def default_params(self) -> GridParams:
        return self.make_params(self.spec)

    def make_params(self, spec: MapSpec | str) -> GridParams:
        """Params that start from another map (text or parsed) of the same static shape: the
        same size, names, predicates and actions. Such maps give hand-placed starts (the
        authors' per-sub-task start maps) or a batch of layouts for one compiled step."""
        spec = parse_map(spec) if isinstance(spec, str) else spec
        mine, theirs = self._static(self.spec), self._static(spec)
        for what, a, b in zip(("size", "names", "predicates", "terminal", "actions",
                               "random start cells", "pickup rule"), mine, theirs):
            if a != b:
                raise MapError(f"the map does not fit this env: its {what}, {b}, is not {a}")
        return GridParams(
            grid=jnp.asarray(spec.grid), start_pos=jnp.asarray(spec.start_pos, jnp.int32),
            start_dir=jnp.asarray(spec.start_dir, jnp.int32),
            start_carry=jnp.asarray(spec.start_carry, jnp.uint8),
            max_steps_in_episode=spec.max_steps)

    @staticmethod
    def _static(spec: MapSpec):
        return (spec.grid.shape, spec.names, spec.predicates, spec.terminal, spec.actions,
                spec.placements, spec.pickup_swap)

    def action_space(self, params: GridParams | None = None) -> spaces.Discrete:
        return spaces.Discrete(self.num_actions)

    def observation_space(self, params: GridParams | None = None) -> spaces.Dict:
        h, w = (self.view_size, self.view_size) if self.view_size else (self.height, self.width)
        return spaces.Dict({
            "image": spaces.Box(0, 255, (h, w, 3), jnp.uint8),
            "direction": spaces.Box(0, 3, (), jnp.uint8),
            "carrying": spaces.Box(0, 255, (3,), jnp.uint8),
        })

    def reset_env(self, key: jax.Array, params: GridParams):
        random_dir = jax.random.randint(key, (), 0, 4, dtype=jnp.int32)
        grid = params.grid
        if self.spec.placements:
            counts = jnp.array([len(cells) for cells in self.spec.placements])
            grid = self.place(grid, jax.random.randint(jax.random.fold_in(key, 1),
                                                       counts.shape, 0, counts))
        state = GridState(
            time=jnp.int32(0), grid=grid, pos=params.start_pos,
            dir=jnp.where(params.start_dir < 0, random_dir, params.start_dir),
            carry=params.start_carry)
        return self.get_obs(state, params), state

    def place(self, grid: jax.Array, choice) -> jax.Array:
        """The grid with marked object i moved from its own cell to its cell ``choice[i]``
        (0: stays), in the order of ``spec.placements``. The two cells swap, so an object
        that has left its own cell (a start map where it is carried) is not duplicated."""
        for i, cells in enumerate(self.spec.placements):
            (x0, y0), xy = cells[0], jnp.asarray(cells)[choice[i]]
            here, there = grid[y0, x0], grid[xy[1], xy[0]]
            grid = grid.at[xy[1], xy[0]].set(here).at[y0, x0].set(there)
        return grid

    def step_env(self, key: jax.Array, state: GridState, action, params: GridParams):
        """One transition without auto-reset: ``(obs, state, reward, terminated, info)``."""
        n = self.num_actions
        act = jnp.asarray(self._action_ids)[jnp.where((action >= 0) & (action < n), action, n)]
        vec = jnp.asarray(O.DIR_VEC)[state.dir]
        front = state.pos + vec
        inside = (front >= 0).all() & (front < jnp.array([self.width, self.height])).all()
        fx = jnp.clip(front[0], 0, self.width - 1)
        fy = jnp.clip(front[1], 0, self.height - 1)
        cell = state.grid[fy, fx]
        obj = jnp.where(inside, cell[O.OBJ], O.WALL)
        carry = state.carry
        hands_free = carry[0] == O.EMPTY
        is_door = obj == O.DOOR

        takes = (act == O.PICKUP) & jnp.asarray(O.PICKABLE)[obj]
        pickup = takes if self.spec.pickup_swap else takes & hands_free
        drop = (act == O.DROP) & ~hands_free & (obj == O.EMPTY)
        has_its_key = (carry[0] == O.KEY) & (carry[1] == cell[O.COLOUR])
        unlockable = (cell[O.STATE] != O.LOCKED) | has_its_key
        toggle = (act == O.TOGGLE) & is_door & unlockable
        spray = (act == O.SPRAY) & (obj == O.FIRE) & (carry[0] == O.EXTINGUISHER)
        no_fire = ~(state.grid[..., O.OBJ] == O.FIRE).any()
        save = (act == O.SAVE) & (obj == O.SURVIVOR) & no_fire

        empty_cell = jnp.array([O.EMPTY, 0, 0, 0], jnp.uint8)
        dropped = jnp.stack([carry[0], carry[1], jnp.uint8(0), carry[2]])
        door_state = jnp.where(cell[O.STATE] == O.OPEN, O.CLOSED, O.OPEN).astype(jnp.uint8)
        vacated = jnp.where(pickup & ~hands_free, dropped, empty_cell)  # a swap: the old item
        new_cell = jnp.where(pickup | spray | save, vacated,
                             jnp.where(drop, dropped, cell.at[O.STATE].set(
                                 jnp.where(toggle, door_state, cell[O.STATE]))))
        grid = state.grid.at[fy, fx].set(new_cell)
        new_carry = jnp.where(pickup, cell[jnp.array([O.OBJ, O.COLOUR, O.NAME])],
                              jnp.where(drop, jnp.array([O.EMPTY, 0, 0], jnp.uint8), carry))

        walkable = jnp.asarray(O.WALKABLE)[obj] | (is_door & (cell[O.STATE] == O.OPEN))
        move = (act == O.FORWARD) & walkable
        turn = (act == O.RIGHT).astype(jnp.int32) - (act == O.LEFT).astype(jnp.int32)
        state = GridState(
            time=state.time + 1, grid=grid, pos=jnp.where(move, front, state.pos),
            dir=(state.dir + turn) % 4, carry=new_carry)

        labels = self.labels(state, params)
        terminated = grid[state.pos[1], state.pos[0], O.OBJ] == O.LAVA
        if self.terminal:
            terminated |= labels[jnp.array(self.terminal)].any()
        obs = self.get_obs(state, params)
        return obs, state, jnp.float32(0.0), terminated, {"labels": labels}

    def get_obs(self, state: GridState, params: GridParams | None = None, key=None) -> dict:
        """``image`` uint8[H, W, 3] (object, colour, state) per cell, the agent's cell shown
        as (agent, 0, direction) like minigrid's FullyObsWrapper; or the egocentric view.
        ``direction`` uint8; ``carrying`` uint8[3] (object, colour, name id) of the held item."""
        if self.view_size:
            image = self._egocentric(state)
        else:
            agent = jnp.stack([jnp.uint8(O.AGENT), jnp.uint8(0), state.dir.astype(jnp.uint8)])
            image = state.grid[..., :3].at[state.pos[1], state.pos[0]].set(agent)
        return {"image": image, "direction": state.dir.astype(jnp.uint8), "carrying": state.carry}

    def _egocentric(self, state: GridState) -> jax.Array:
        k = self.view_size
        fwd = jnp.asarray(O.DIR_VEC)[state.dir]
        right = jnp.stack([-fwd[1], fwd[0]])
        ahead = (k - 1 - jnp.arange(k))[:, None, None]  # view row 0 is the farthest
        side = (jnp.arange(k) - k // 2)[None, :, None]
        xy = state.pos + ahead * fwd + side * right  # [k, k, 2] world (x, y) of each view cell
        inside = ((xy >= 0) & (xy < jnp.array([self.width, self.height]))).all(-1)
        cells = state.grid[jnp.clip(xy[..., 1], 0, self.height - 1),
                           jnp.clip(xy[..., 0], 0, self.width - 1), :3]
        wall = jnp.array([O.WALL, O.COLOUR_CODES["grey"], 0], jnp.uint8)
        return jnp.where(inside[..., None], cells, wall)

    def labels(self, state: GridState, params: GridParams | None = None) -> jax.Array:
        """bool[P], in ``predicate_names`` order, of the map's predicates in ``state``."""
        under = state.grid[state.pos[1], state.pos[0], O.OBJ]
        values = []
        for _, kind, arg in self.predicates:
            if kind == "carrying":
                values.append((state.carry[0] != O.EMPTY) & (state.carry[2] == arg))
            elif kind == "on":
                values.append(under == arg)
            elif kind == "open":
                values.append(((state.grid[..., O.NAME] == arg)
                               & (state.grid[..., O.STATE] == O.OPEN)).any())
            else:  # "gone"
                values.append(~(state.grid[..., O.NAME] == arg).any() & (state.carry[2] != arg))
        return jnp.stack(values) if values else jnp.zeros((0,), bool)

    def label_values(self, state: GridState, params: GridParams | None = None) -> jax.Array:
        """float32[P]: quantitative labels, > 0 exactly when the predicate holds (the convention
        of lsts_jax.tasks), for DiRL's dense edge reward, which needs to know how far a false
        predicate is from holding: 1 where it holds, else minus the Manhattan distance from the
        agent to the nearest cell that can make it hold (the item to carry, the door to open,
        the object to remove, the object to stand on; the grid's height plus width when no cell
        can). Walls are ignored, as DiRL's own room predicates ignore them: one masked minimum
        over the grid, where a BFS would cost a search per state."""
        ys, xs = jnp.indices((self.height, self.width))
        distance = jnp.abs(xs - state.pos[0]) + jnp.abs(ys - state.pos[1])
        far = self.height + self.width
        nearest = []
        for _, kind, arg in self.predicates:
            channel = O.OBJ if kind == "on" else O.NAME
            target = state.grid[..., channel] == arg
            nearest.append(jnp.where(target, distance, far).min())
        nearest = jnp.stack(nearest) if nearest else jnp.zeros((0,), jnp.int32)
        return jnp.where(self.labels(state, params), 1.0, -nearest).astype(jnp.float32)


def from_map(text: str, view_size: int = 0, max_steps: int | None = None):
    """(env, params) for a map text; ``max_steps`` overrides the map's time limit."""
    env = GridWorld(parse_map(text), view_size=view_size)
    params = env.default_params
    if max_steps is not None:
        params = params.replace(max_steps_in_episode=max_steps)
    return env, params


def make(name: str, view_size: int = 0, max_steps: int | None = None):
    """(env, params) for a built-in map (``"nine_rooms"``); see :func:`from_map`."""
    if name not in MAPS:
        raise ValueError(f"unknown gridworld {name!r}; known: {', '.join(MAPS)}")
    return from_map(MAPS[name], view_size=view_size, max_steps=max_steps)

"""Maps written as text, and the built-in maps.

A map is a block of grid rows, one character per cell, then (after a blank line) an optional
attribute section. Rows and columns count from 0: the cell at row ``y``, column ``x`` is the
position ``(x, y)``, x to the right and y down, as in minigrid and the paper's figure.

Legend::

    #  wall          .  empty          _  floor (walkable tile)   ~  lava (ends the episode)
    G  goal          D  door           K  key                     E  fire extinguisher
    F  fire          S  survivor       A  agent, random start direction
    >  v  <  ^       agent facing right / down / left / up (the cell beneath is empty)
    k  e  s  f  g    another cell where the map's one K / E / S / F / G may start: each reset
                     puts that object on its own cell or one of its marked cells, uniformly
                     (the marked cells are empty otherwise)

Attribute section, one statement a line; ``;`` starts a comment::

    K@1,1 colour=yellow name=hard_key   attributes of the object at x=1, y=1 (the character
                                        must match the grid: a guard against typos)
    K colour=red                        attributes of every cell showing that character
    D@3,1 state=locked                  door state: locked | closed | open (default closed)
    A@7,7 dir=up carry=key carry_colour=yellow carry_name=easy_key
                                        the agent: start direction (right|down|left|up|random)
                                        and an item it holds at the start
    predicate hard_key carrying hard_key   a label: carrying NAME | on OBJECT | open NAME |
                                        gone NAME (no cell holds NAME and it is not carried)
    terminal lava                       predicates that end the episode (stepping on lava
                                        always does)
    actions left right forward pickup drop toggle spray save
                                        the enabled actions, in global order (default: the
                                        first six)
    pickup swap                         pickup with full hands swaps the held item for the one
                                        in front (default: pickup needs empty hands)
    max_steps 100                       the episode's time limit (default 100)

Every object takes ``colour=`` (or ``color=``) and ``name=``; names are what predicates refer
to, and several objects may share one (``gone fire`` holds once every fire is out). Defaults:
keys and doors yellow, walls grey, goal green. A bad map raises :class:`MapError` naming the
row and column (or the attribute line) at fault.
"""

import dataclasses

import numpy as np

from . import objects as O

LEGEND = {
    "#": O.WALL, ".": O.EMPTY, "_": O.FLOOR, "~": O.LAVA, "G": O.GOAL, "D": O.DOOR,
    "K": O.KEY, "E": O.EXTINGUISHER, "F": O.FIRE, "S": O.SURVIVOR,
}
AGENT_CHARS = {"A": -1, ">": 0, "v": 1, "<": 2, "^": 3}
PLACE_CHARS = {ch.lower(): ch for ch in "KESFG"}  # marks of a random start cell
PREDICATE_KINDS = ("carrying", "on", "open", "gone")
DEFAULT_MAX_STEPS = 100


class MapError(ValueError):
    """A map text that cannot describe a gridworld; the message names the row and column."""


@dataclasses.dataclass(frozen=True)
class MapSpec:
    """A parsed map: numpy arrays and plain tuples, turned into env + params by GridWorld.

    ``grid`` is uint8[H, W, 4] with channels (object, colour, state, name id); name id ``i``
    (1-based, 0 = unnamed) is ``names[i - 1]``, names sorted. ``predicates`` holds (label, kind,
    argument) with the argument already resolved to an object code or a name id.
    """

    grid: np.ndarray
    start_pos: tuple[int, int]
    start_dir: int  # -1: uniformly random at every reset
    start_carry: tuple[int, int, int]  # (object, colour, name id); object EMPTY when nothing
    names: tuple[str, ...]
    predicates: tuple[tuple[str, str, int], ...]
    terminal: tuple[str, ...]
    actions: tuple[str, ...]
    max_steps: int
    # Random start cells: per object, its own (x, y) first, then the cells marked for it.
    placements: tuple[tuple[tuple[int, int], ...], ...] = ()
    pickup_swap: bool = False


def _at(y, x):
    return f"row {y}, column {x}"


def _grid_rows(lines):
    """Split the text into grid rows (with their line numbers) and attribute lines."""
    rows, i = [], 0
    while i < len(lines) and not lines[i].strip():
        i += 1  # leading blank lines
    while i < len(lines) and lines[i].strip():
        rows.append(lines[i].rstrip())
        i += 1
    rest = [(n + 1, line.split(";", 1)[0].split()) for n, line in enumerate(lines) if n >= i]
    return rows, [(n, toks) for n, toks in rest if toks]


def _lookup(table, value, what, where):
    if value not in table:
        raise MapError(f"{where}: unknown {what} {value!r}; expected one of {', '.join(table)}")
    return table[value]


def parse_map(text: str) -> MapSpec:
    """Parse a map text (format in this module's docstring) into a :class:`MapSpec`."""
    rows, statements = _grid_rows(text.splitlines())
    if not rows:
        raise MapError("the map has no grid rows")
    width = len(rows[0])
    for y, row in enumerate(rows):
        if len(row) != width:
            x = min(len(row), width)
            raise MapError(
                f"ragged map: row {y} has {len(row)} cells but row 0 has {width} "
                f"(first difference at {_at(y, x)})")
    grid = np.zeros((len(rows), width, 4), dtype=np.uint8)
    agent, marks = None, {}
    for y, row in enumerate(rows):
        for x, ch in enumerate(row):
            if ch in PLACE_CHARS:
                marks.setdefault(PLACE_CHARS[ch], []).append((x, y))
                ch = "."
            if ch in AGENT_CHARS:
                if agent is not None:
                    raise MapError(f"a second agent at {_at(y, x)}; the first is at "
                                   f"{_at(agent[1], agent[0])}")
                agent, ch = (x, y, AGENT_CHARS[ch]), "."
            if ch not in LEGEND:
                raise MapError(f"unknown map character {ch!r} at {_at(y, x)}")
            code = LEGEND[ch]
            grid[y, x] = (code, O.COLOUR_CODES[O.DEFAULT_COLOUR[code]], 0, 0)
            if code == O.DOOR:
                grid[y, x, O.STATE] = O.CLOSED
    if agent is None:
        raise MapError("the map has no agent: put 'A' (or one of > v < ^) on a free cell")

    state = _Attributes(rows, grid, agent)
    for line, toks in statements:
        state.apply(line, toks)
    return dataclasses.replace(state.finish(), placements=_placements(rows, marks))


def _placements(rows, marks):
    """Per marked object, its own cell then its marked cells, in the order of the objects'
    cells (row by row). A mark must name one object: the map holds exactly one of that letter."""
    out = []
    for ch, cells in marks.items():
        own = [(x, y) for y, row in enumerate(rows) for x, c in enumerate(row) if c == ch]
        if len(own) != 1:
            x, y = cells[0]
            raise MapError(f"the mark {ch.lower()!r} at {_at(y, x)} needs exactly one {ch!r} "
                           f"on the map, found {len(own)}")
        out.append((own[0], *cells))
    return tuple(sorted(out, key=lambda p: (p[0][1], p[0][0])))


class _Attributes:
    """Applies attribute statements to a parsed grid; then validates the whole map."""

    def __init__(self, rows, grid, agent):
        self.rows, self.grid = rows, grid
        self.start_pos, self.start_dir = agent[:2], agent[2]
        self.carry, self.carry_colour = [O.EMPTY, 0, 0], None
        self.names, self.predicates, self.terminal = [], [], []
        self.actions, self.max_steps = O.BASE_ACTIONS, DEFAULT_MAX_STEPS
        self.pickup_swap = False

    def name_id(self, name):
        if name not in self.names:
            self.names.append(name)
        return self.names.index(name) + 1

    def apply(self, line, toks):
        where = f"line {line}"
        head, args = toks[0], toks[1:]
        if head == "predicate":
            if len(args) != 3:
                raise MapError(f"{where}: expected 'predicate LABEL KIND ARGUMENT'")
            self.predicates.append((line, *args))
        elif head == "terminal":
            self.terminal.extend(args)
        elif head == "actions":
            unknown = [a for a in args if a not in O.ACTIONS]
            if unknown or list(args) != [a for a in O.ACTIONS if a in args]:
                raise MapError(f"{where}: actions must be a subsequence of {' '.join(O.ACTIONS)}")
            self.actions = tuple(args)
        elif head == "pickup":
            if args != ["swap"]:
                raise MapError(f"{where}: expected 'pickup swap'")
            self.pickup_swap = True
        elif head == "max_steps":
            if len(args) != 1 or not args[0].isdigit() or int(args[0]) < 1:
                raise MapError(f"{where}: expected 'max_steps N' with N >= 1")
            self.max_steps = int(args[0])
        else:
            self.apply_target(where, head, args)

    def cells(self, where, target):
        """The (x, y) cells a target such as 'K@1,1', 'K' or 'A' names."""
        ch, _, pos = target.partition("@")
        if len(ch) != 1 or (ch not in LEGEND and ch not in AGENT_CHARS):
            raise MapError(f"{where}: unknown statement or map character {target!r}")
        if not pos:
            found = [(x, y) for y, row in enumerate(self.rows)
                     for x, c in enumerate(row) if c == ch]
            if not found:
                raise MapError(f"{where}: the map has no {ch!r} cell")
            return ch, found
        try:
            x, y = (int(v) for v in pos.split(","))
        except ValueError:
            raise MapError(f"{where}: bad position {pos!r}; write it as X,Y") from None
        if not (0 <= y < len(self.rows) and 0 <= x < len(self.rows[0])):
            raise MapError(f"{where}: {_at(y, x)} is outside the map")
        if self.rows[y][x] != ch:
            raise MapError(f"{where}: {_at(y, x)} holds {self.rows[y][x]!r}, not {ch!r}")
        return ch, [(x, y)]

    def apply_target(self, where, target, args):
        ch, cells = self.cells(where, target)
        for arg in args:
            key, eq, value = arg.partition("=")
            if not eq:
                raise MapError(f"{where}: expected KEY=VALUE, got {arg!r}")
            for x, y in cells:
                if ch in AGENT_CHARS:
                    self.set_agent(where, key, value)
                else:
                    self.set_cell(where, self.grid[y, x], key, value)

    def set_cell(self, where, cell, key, value):
        if key in ("colour", "color"):
            cell[O.COLOUR] = _lookup(O.COLOUR_CODES, value, "colour", where)
        elif key == "name":
            cell[O.NAME] = self.name_id(value)
        elif key == "state" and cell[O.OBJ] == O.DOOR:
            cell[O.STATE] = _lookup({s: i for i, s in enumerate(O.DOOR_STATES)}, value,
                                    "door state", where)
        else:
            raise MapError(f"{where}: {O.OBJECT_NAMES[int(cell[O.OBJ])]} has no attribute {key!r}")

    def set_agent(self, where, key, value):
        if key == "dir":
            self.start_dir = _lookup({**dict(zip(O.DIRECTIONS, range(4))), "random": -1},
                                     value, "direction", where)
        elif key == "carry":
            code = _lookup(O.OBJECT_CODES, value, "object", where)
            if not O.PICKABLE[code]:
                raise MapError(f"{where}: the agent cannot carry a {value}")
            self.carry[0] = code
        elif key == "carry_colour" or key == "carry_color":
            self.carry_colour = _lookup(O.COLOUR_CODES, value, "colour", where)
        elif key == "carry_name":
            self.carry[2] = self.name_id(value)
        else:
            raise MapError(f"{where}: the agent has no attribute {key!r}")

    def resolve_predicate(self, line, label, kind, arg):
        where = f"line {line}"
        if kind not in PREDICATE_KINDS:
            raise MapError(f"{where}: unknown predicate kind {kind!r}; expected one of "
                           f"{', '.join(PREDICATE_KINDS)}")
        if kind == "on":
            return label, kind, _lookup(O.OBJECT_CODES, arg, "object", where)
        if arg not in self.names:
            raise MapError(f"{where}: no object is named {arg!r}")
        return label, kind, self.names.index(arg) + 1

    def finish(self):
        x0, y0 = self.start_pos
        if self.carry[0] == O.EMPTY:
            if self.carry[2] or self.carry_colour is not None:
                raise MapError("the agent has carry_name or carry_colour but no carry= object")
        else:
            default = O.COLOUR_CODES[O.DEFAULT_COLOUR[self.carry[0]]]
            self.carry[1] = default if self.carry_colour is None else self.carry_colour
        keys = {int(c) for c in self.grid[self.grid[..., O.OBJ] == O.KEY][:, O.COLOUR]}
        if self.carry[0] == O.KEY:
            keys.add(self.carry[1])
        for y, x in zip(*np.nonzero((self.grid[..., O.OBJ] == O.DOOR)
                                    & (self.grid[..., O.STATE] == O.LOCKED))):
            colour = int(self.grid[y, x, O.COLOUR])
            if colour not in keys:
                raise MapError(f"the locked {O.COLOURS[colour]} door at {_at(y, x)} cannot be "
                               f"opened: the map has no {O.COLOURS[colour]} key")
        # Name ids in sorted name order: maps that differ only in layout get the same ids,
        # so their params fit one env (GridWorld.make_params).
        order = sorted(self.names)
        remap = np.array([0] + [order.index(n) + 1 for n in self.names], dtype=np.uint8)
        self.grid[..., O.NAME] = remap[self.grid[..., O.NAME]]
        self.carry[2], self.names = int(remap[self.carry[2]]), order
        predicates = tuple(self.resolve_predicate(*p) for p in self.predicates)
        labels = [p[0] for p in predicates]
        if len(set(labels)) != len(labels):
            raise MapError(f"predicate labels must be unique, got {labels}")
        for t in self.terminal:
            if t not in labels:
                raise MapError(f"terminal {t!r} is not a declared predicate")
        return MapSpec(
            grid=self.grid, start_pos=(x0, y0), start_dir=self.start_dir,
            start_carry=tuple(self.carry), names=tuple(self.names), predicates=predicates,
            terminal=tuple(self.terminal), actions=self.actions, max_steps=self.max_steps,
            pickup_swap=self.pickup_swap)


# The authors' released 10x10 NineRooms map (lsts-icaps-24, minigrid/envs/ninerooms2.py):
# both yellow keys open the locked yellow door; the lava row has a single gap at (1, 5).
NINE_ROOMS = """\
##########
#K.D...G.#
#..#.....#
#.########
#........#
#.~~~~~~~#
#........#
#A.....K.#
#........#
##########

K@1,1 name=hard_key
K@7,7 name=easy_key
D@3,1 state=locked name=door
A@1,7 dir=random
predicate hard_key carrying hard_key
predicate easy_key carrying easy_key
predicate door_open open door
predicate goal on goal
predicate lava on lava
max_steps 100
"""

# A one-corridor map for CPU checks of whole runs: key, locked door, goal in a row (8 steps).
KEY_CORRIDOR = """\
#########
#>.K.D.G#
#########

K@3,1 name=key
D@5,1 state=locked name=door
predicate key carrying key
predicate door_open open door
predicate goal on goal
max_steps 100
"""

# Search and rescue (docs/SEARCH_RESCUE.md): a 13x13 building of four rooms off one hallway.
# The agent starts in the south-west room with the key; the extinguisher lies in the north-west
# room, the survivor is trapped in the north-east room behind two fire cells, and the exit is in
# the south-east room behind the locked door, past a lava strip. Each reset puts the
# extinguisher on E or an e cell and the survivor on S or an s cell (16 layouts). Hands hold one
# item and there is no drop: pickup swaps the held item for the one in front.
SEARCH_RESCUE = """\
#############
#....e#...s.#
#.E...#.S...#
#...e.#.....#
#e....#s.F.s#
###.#####F###
#...........#
#####.###D###
#.....#.....#
#..^..#.....#
#.....#~~~~.#
#K....#....G#
#############

K@1,11 name=key
D@9,7 state=locked name=door
E@2,2 name=extinguisher
F name=fire
S@8,2 name=survivor
actions left right forward pickup toggle spray save
pickup swap
predicate door_open open door
predicate has_extinguisher carrying extinguisher
predicate fire_out gone fire
predicate survivor_saved gone survivor
predicate at_exit on goal
predicate lava on lava
max_steps 500
"""

# The same building with the key in the hallway, beside the locked door (10, 6), instead of the
# south-west room's far corner. There, once the extinguisher is in hand, no door edge of the
# spec's lattice has a single success under random actions (benchmarks/search_rescue_edges.py),
# and LSTS never learned one on the CPU; here the key lies on the way from every room to the
# door (docs/SEARCH_RESCUE.md, "The hall-key variant"). Derived from SEARCH_RESCUE so that the
# two differ in the key alone.
SEARCH_RESCUE_HALL_KEY = (SEARCH_RESCUE.replace("#K....#....G#", "#.....#....G#")
                          .replace("#...........#", "#.........K.#")
                          .replace("K@1,11 name=key", "K@10,6 name=key"))

MAPS = {"nine_rooms": NINE_ROOMS, "key_corridor": KEY_CORRIDOR, "search_rescue": SEARCH_RESCUE,
        "search_rescue_hall_key": SEARCH_RESCUE_HALL_KEY}

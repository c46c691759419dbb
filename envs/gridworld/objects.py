"""The gridworld's vocabulary: object, colour, door-state, direction and action codes.

Object, colour and door-state codes are minigrid's (empty 1, wall 2, floor 3, door 4, key 5,
goal 8, lava 9, agent 10; red 0 ... grey 5; door open 0, closed 1, locked 2), so an observation
reads the same as the authors' ``FullyObsWrapper`` image. The search-and-rescue objects take the
next free codes. Every table here is indexed by these codes, so the step function can look a
property up with one gather instead of branching on the object.
"""

import numpy as np

# Object codes (cell channel OBJ). 6 (ball) and 7 (box) are minigrid's, unused here.
EMPTY, WALL, FLOOR, DOOR, KEY, GOAL, LAVA, AGENT = 1, 2, 3, 4, 5, 8, 9, 10
EXTINGUISHER, FIRE, SURVIVOR = 11, 12, 13
OBJECT_NAMES = {
    EMPTY: "empty", WALL: "wall", FLOOR: "floor", DOOR: "door", KEY: "key", GOAL: "goal",
    LAVA: "lava", AGENT: "agent", EXTINGUISHER: "extinguisher", FIRE: "fire",
    SURVIVOR: "survivor",
}
OBJECT_CODES = {name: code for code, name in OBJECT_NAMES.items()}
NUM_OBJECTS = 16  # size of the property tables below (codes < 16)

COLOURS = ("red", "green", "blue", "purple", "yellow", "grey")
COLOUR_CODES = {name: code for code, name in enumerate(COLOURS)}
DEFAULT_COLOUR = {
    EMPTY: "red", WALL: "grey", FLOOR: "blue", DOOR: "yellow", KEY: "yellow", GOAL: "green",
    LAVA: "red", EXTINGUISHER: "red", FIRE: "red", SURVIVOR: "purple",
}  # EMPTY's colour code is 0, as minigrid encodes an empty cell (1, 0, 0)

OPEN, CLOSED, LOCKED = 0, 1, 2
DOOR_STATES = ("open", "closed", "locked")

# Cell channels of the state's grid array [H, W, 4]; observations show the first three.
OBJ, COLOUR, STATE, NAME = 0, 1, 2, 3

# Directions, minigrid's: 0 right (+x), 1 down (+y), 2 left, 3 up. Positions are (x, y).
DIRECTIONS = ("right", "down", "left", "up")
DIR_VEC = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int32)  # (dx, dy)

# Global action ids. minigrid's "done" (6) is dropped, as the authors dropped it; the
# search-and-rescue actions follow. A domain enables a subset (see GridWorld.actions).
ACTIONS = ("left", "right", "forward", "pickup", "drop", "toggle", "spray", "save")
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, SPRAY, SAVE = range(len(ACTIONS))
NOOP = len(ACTIONS)  # what an out-of-range action index maps to
BASE_ACTIONS = ACTIONS[:6]


def _table(codes):
    table = np.zeros(NUM_OBJECTS, dtype=bool)
    table[list(codes)] = True
    return table


# A door is walkable only while open: the step function adds that case itself.
WALKABLE = _table([EMPTY, FLOOR, GOAL, LAVA])
PICKABLE = _table([KEY, EXTINGUISHER])

"""Shared fixtures: the paper's gridworld objective and its domain's predicate order."""

import pytest

GRID_SPEC = ("((achieve hard_key or achieve easy_key) ; achieve door_open ; achieve goal) "
             "ensuring !lava")
GRID_PREDICATES = ("hard_key", "easy_key", "door_open", "goal", "lava")


@pytest.fixture
def grid_spec():
    return GRID_SPEC


@pytest.fixture
def grid_predicates():
    return GRID_PREDICATES

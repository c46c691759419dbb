"""Built-in domains, one module each; importing this package registers them all.

Each module turns one environment into a `lsts_jax.domain.Domain` (predicates, network features,
default spec, optional hand-placed starts) under a registry name. A module whose environment
needs an optional dependency (MuJoCo for Panda) imports it inside its factory, so that the
registry itself always imports.
"""

from . import gridworld  # noqa: F401
from . import turtlebot  # noqa: F401
from . import search_rescue  # noqa: F401
from . import panda  # noqa: F401
from . import planar_push  # noqa: F401

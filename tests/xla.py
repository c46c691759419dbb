"""The suite compiles with most XLA optimisations off (conftest.py): its tests spend more time
compiling programs than running them. The few that run one program long enough to repay the
optimiser switch it back on around that program."""

import contextlib

import jax

FLAG = "jax_disable_most_optimizations"


@contextlib.contextmanager
def optimised():
    """Compiles what runs inside with XLA's usual optimisations, whatever the suite's setting."""
    before = jax.config.values[FLAG]
    jax.config.update(FLAG, False)
    try:
        yield
    finally:
        jax.config.update(FLAG, before)

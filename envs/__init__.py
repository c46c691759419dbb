"""Domains, installed as ``lsts_jax.envs``: each a pure-JAX environment with ``reset``, ``step``
and ``labels``. ``gridworld`` holds the engine and the paper's NineRooms map."""

"""lsts_jax: LSTS (ICAPS 2024) and its baselines as a JAX trainer."""

__version__ = "0.1.0"

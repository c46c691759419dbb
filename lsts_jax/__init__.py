"""lsts_jax: LSTS (ICAPS 2024) and its baselines as a JAX trainer.

Importing the package turns off JAX's asynchronous dispatch on the CPU backend: with it on,
long sequences of the Student's compiled chunks deadlocked XLA:CPU here (jax 0.10.2, 2 cores;
the process sat idle inside a device->host copy). GPU dispatch is unaffected.
"""

import jax

jax.config.update("jax_cpu_enable_async_dispatch", False)

__version__ = "0.1.0"

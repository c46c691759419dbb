"""Trials as a sharded batch axis: a 1-D device mesh over the leading trial axis.

Every per-trial array (carry, plans) has the trial axis first, so one NamedSharding with
PartitionSpec("trials") places trials across the local devices and jit partitions the vmapped
chunk program accordingly: no home-made scheduler. With one device (or a trial count the device
count does not divide) everything stays on the default device. Across hosts, initialise
`jax.distributed` first (docs/DISTRIBUTED.md); `jax.devices()` then spans every host.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def trial_sharding(num_trials: int, devices=None) -> NamedSharding | None:
    """A sharding of the trial axis over `devices` (default: all), or None when not useful."""
    devices = list(jax.devices() if devices is None else devices)
    if len(devices) < 2 or num_trials % len(devices):
        return None
    return NamedSharding(Mesh(np.array(devices), ("trials",)), PartitionSpec("trials"))


def place(tree, sharding: NamedSharding | None):
    """Put every leaf (trial axis first) under `sharding`; identity when it is None."""
    if sharding is None:
        return tree
    return jax.tree.map(lambda x: jax.device_put(x, sharding), tree)

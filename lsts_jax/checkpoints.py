"""Checkpoint files that store a run's state as its change from the run's start.

Most of a carry is still what it was at the start. On search and rescue each of the 33 edges
has its own actor and critic, LSTS trains only the few edges its teacher reaches, and the others
keep their initial weights and zero Adam moments. As raw arrays, ten trials are 223 MB, and the
GPU machine returns at most 64 MiB a call, so a cut-off Table 2 could not be resumed. So each
array is stored against the same array of the initial carry, which the run rebuilds from its
seeds: a bit mask of the elements that changed, and only those elements. The masks are zlib'd
(mostly constant, they shrink to almost nothing, fast); the changed elements are not (trained
weights do not compress, and zlib would cost about a second a checkpoint at Table 2's size).

A filled replay buffer (the HER Student's) has changed everywhere, and half of it is the
observation after each step, which is the next row's observation except where a segment ended
(98 % of a Panda run's rows). gzip cannot find those repeats, megabytes apart, so a Student can
name a *reference* for such leaves, computed from other leaves of the same carry
(`Student.checkpoint_reference`): the leaf is then stored against it with the same mask and
values, and a next_obs costs a few percent of its size.

Restoring is exact, bit for bit. Elements are compared as unsigned integers of the same width,
so a -0.0 stays -0.0 and a NaN stays the NaN it was, and an element counted as unchanged takes
the initial value, which is the same bits.
"""

from __future__ import annotations

import pickle
import zlib

import jax
import numpy as np

MAGIC = b"lsts-jax checkpoint v3\n"
READABLE = (MAGIC, b"lsts-jax checkpoint v2\n")   # v2: the same without references


def bits(x: np.ndarray) -> np.ndarray:
    """`x` flattened and viewed as unsigned integers of its element width: equal bits are equal
    elements (a -0.0 is not 0.0, a NaN equals itself), what a checkpoint compares and stores."""
    x = np.ascontiguousarray(x).reshape(-1)
    return x.view(np.dtype(f"u{x.dtype.itemsize}"))


def _pack(x, ref) -> dict:
    x, ref = np.asarray(x), np.asarray(ref)
    if x.shape != ref.shape or x.dtype != ref.dtype:
        raise ValueError(f"checkpoint: an array of {x.shape} {x.dtype} against an initial "
                         f"{ref.shape} {ref.dtype}")
    changed = bits(x) != bits(ref)
    return {"changed": zlib.compress(np.packbits(changed).tobytes(), 1),
            "values": bits(x)[changed]}


def _unpack(ref, packed: dict) -> np.ndarray:
    ref = np.asarray(ref)
    out = bits(ref).copy()
    mask = np.frombuffer(zlib.decompress(packed["changed"]), np.uint8)
    changed = np.unpackbits(mask, count=out.size).astype(bool)
    out[changed] = packed["values"]
    return out.view(ref.dtype).reshape(ref.shape)


def encode(state: dict, initial_carry, reference=None) -> bytes:
    """The bytes of a checkpoint `state` whose "carry" is stored against `initial_carry`, or
    against `reference(initial_carry, carry)`: a carry-shaped tree that may replace leaves of
    the initial carry by arrays computed from the carry's *other* leaves, those it leaves at
    their initial value (decoding rebuilds these first, then the reference from them)."""
    carry = state["carry"]
    ref = initial_carry if reference is None else reference(initial_carry, carry)
    packed = dict(state, carry=jax.tree.map(_pack, carry, ref), referenced=reference is not None)
    return MAGIC + pickle.dumps(packed, protocol=pickle.HIGHEST_PROTOCOL)


def decode(data: bytes, initial_carry, reference=None) -> dict:
    """The state that `encode` stored, its carry rebuilt on `initial_carry` (and the
    `reference` it was stored with)."""
    head = next((m for m in READABLE if data.startswith(m)), None)
    if head is None:
        raise ValueError("not a checkpoint of this version of lsts-jax")
    try:
        state = pickle.loads(data[len(head):])
        packed = state["carry"]
        carry = jax.tree.map(_unpack, initial_carry, packed)
        if state.pop("referenced", False):
            if reference is None:
                raise ValueError("it was stored against a reference that was not given")
            ref = reference(initial_carry, carry)    # only its replaced leaves decode again
            carry = jax.tree.map(lambda i, r, p, c: c if r is i else _unpack(r, p),
                                 initial_carry, ref, packed, carry)
        state["carry"] = carry
    except (zlib.error, pickle.UnpicklingError, EOFError, ValueError, TypeError) as err:
        raise ValueError(f"a damaged checkpoint ({err})") from None
    return state

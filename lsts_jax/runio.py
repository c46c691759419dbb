"""Run directories that can be trusted: atomic files, and the provenance every result records."""

from __future__ import annotations

import datetime
import io
import json
import os
import platform
import tempfile
from importlib import metadata

import numpy as np


def write_bytes(path: str, data: bytes) -> None:
    """Write `path` so that it is either absent or complete (temp file, fsync, rename)."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _in_dir(path: str) -> str:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    return path


def write_json(path: str, obj) -> None:
    write_bytes(_in_dir(path), (json.dumps(obj, indent=2, default=_plain) + "\n").encode())


def write_npz(path: str, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_bytes(_in_dir(path), buf.getvalue())


def append_jsonl(path: str, records) -> None:
    """Append whole lines (one write per call), so a killed run leaves only complete records."""
    text = "".join(json.dumps(r, default=_plain) + "\n" for r in records)
    with open(path, "a") as f:
        f.write(text)


def _plain(x):
    if isinstance(x, np.generic):
        return x.item()
    if hasattr(x, "__array__"):   # numpy and jax arrays
        return np.asarray(x).tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def utc_now() -> str:
    """This moment in UTC to the second: the `created` stamp of every benchmark result file."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def provenance() -> dict:
    """Package versions and device: what every result file records beside its config."""
    versions = {}
    for pkg in ("lsts-jax", "jax", "jaxlib", "flax", "optax", "chex", "gymnax", "numpy"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {"versions": versions, "python": platform.python_version(),
            "device": device_record(), "host": platform.node()}


def device_record() -> dict:
    """This process's device as result files record it: platform, kind of the first device,
    device count."""
    import jax

    dev = jax.devices()[0]
    return {"platform": dev.platform, "kind": dev.device_kind, "count": jax.device_count()}


def device_history(earlier: dict | None) -> list[dict]:
    """Every device a run has trained on, oldest first: `earlier` is the provenance its
    config.json recorded before a resume (None for a fresh run), and this process's device is
    added unless it is the last one there. A run resumed on another card (an H100's checkpoint
    finished on an H200) then says so instead of naming only the card of its last call."""
    seen = [] if earlier is None else recorded_devices(earlier)
    here = device_record()
    return seen if seen and seen[-1] == here else [*seen, here]


def recorded_devices(record: dict) -> list[dict]:
    """The devices a provenance `record` says its run trained on: its `devices`, or its one
    `device` where it was written before runs kept their history (none if it names none)."""
    if record.get("devices"):
        return list(record["devices"])
    return [record["device"]] if "device" in record else []


def devices_tag(records: list[dict]) -> str:
    """The device name for result files of rows run on `records`: device_tag's when they agree,
    the platform and every card otherwise (gpu-h100-h200). Rows of different platforms raise
    ValueError: a table of CPU and GPU rows would name neither."""
    tags = sorted({device_tag(r) for r in records})
    platforms = {r["platform"] for r in records}
    if len(platforms) > 1:
        raise ValueError(f"rows ran on {' and '.join(tags)}")
    if len(tags) == 1:
        return tags[0]
    (plat,) = platforms
    return plat + "".join(t[len(plat):] for t in tags)


def device_tag(device: dict | None = None) -> str:
    """Short device name for result file names: cpu, gpu-h100, gpu-h200, ...; of this process's
    first device, or of a `provenance()["device"]` record (results gathered on another machine)."""
    if device is None:
        import jax

        dev = jax.devices()[0]
        device = {"platform": dev.platform, "kind": dev.device_kind}
    if device["platform"] == "cpu":
        return "cpu"
    kind = device["kind"].lower()
    for name in ("h200", "h100", "a100", "v100", "l4", "t4"):
        if name in kind:
            return f"{device['platform']}-{name}"
    return device["platform"]

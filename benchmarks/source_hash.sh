#!/usr/bin/env bash
# Prints one hash of the package's sources (lsts_jax/, envs/, pyproject.toml; not __pycache__).
# benchmarks/gpu_wheels.sh stores it beside the wheel it builds (.whl/pkg/SOURCE), and
# benchmarks/gpu_run.sh compares it with the carried tree's before it installs: a GPU call runs
# the wheel's code, so a wheel older than the checkout would spend the call on old code.
set -euo pipefail
cd "$(dirname "$0")/.."
find lsts_jax envs pyproject.toml -type f -not -path '*/__pycache__/*' | LC_ALL=C sort \
    | xargs sha256sum | sha256sum | cut -d' ' -f1

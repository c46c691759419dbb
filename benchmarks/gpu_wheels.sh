#!/usr/bin/env bash
# Builds .whl/, the wheels that benchmarks/gpu_run.sh installs on the GPU machine (Python 3.12,
# x86-64 Linux; its image has jax, flax, optax, chex, numpy, scipy, matplotlib and nothing else
# this package needs). Three folders, so that a call carries only what its commands use:
#   .whl/gridbench  gymnax and what it imports (gridworld, search and rescue, TurtleBot)
#   .whl/mjx        mujoco + mujoco-mjx 3.17.0 (pinned together: unpinned pip pairs mujoco 4.x
#                   with mjx 3.17) and their renderer's needs (Panda; carry it only then)
#   .whl/pkg        this checkout's own package, rebuilt on every run: a call runs the code of
#                   this wheel, not of the working tree it carries
# Usage, from the repository root: bash benchmarks/gpu_wheels.sh (or `make gpu-wheels`).
# Each folder is filled afresh; .whl/ is ignored by git and never committed.
set -euo pipefail
cd "$(dirname "$0")/.."
download() {   # folder, packages...
    local dir=.whl/$1; shift
    rm -rf "$dir" && mkdir -p "$dir"
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
        --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 \
        --platform manylinux2014_x86_64 -d "$dir" "$@"
}
download gridbench gymnax "gymnasium<1.4" farama-notifications six cloudpickle pyyaml
download mjx "mujoco==3.17.0" "mujoco-mjx==3.17.0" glfw pyopengl trimesh
rm -rf .whl/pkg && mkdir -p .whl/pkg
python3 -m pip wheel -q --no-deps . -w .whl/pkg
bash benchmarks/source_hash.sh > .whl/pkg/SOURCE   # gpu_run.sh refuses a wheel of other sources
rm -rf build
ls -1 .whl/*
du -sh .whl   # a call's carried tree must stay under 64 MiB

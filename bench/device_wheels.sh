#!/usr/bin/env bash
# Fetch, here, the packages pavrl needs that the GPU machines' image lacks, as wheels for
# its Python (3.12, x86-64) into .whl/ (git-ignored through .git/info/exclude), for
# bench/device_check.sh. The image brings its own torch (2.11 when last read, against the
# 2.14.1 pavrl pins): torchrl's compiled extension then does not load, which costs only
# prioritized replay (tried here with torch 2.13: the stacked, agent, novelty and engine
# tests pass, the prioritized replay test fails).
set -euo pipefail
cd "$(dirname "$0")/.."
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo '/.whl/' >> .git/info/exclude
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
    --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .whl \
    torchrl==0.14.1 tensordict==0.14.3 hoptorch==0.1.4 pyvers==0.2.3 orjson==3.13.0 \
    gymnasium==1.4.0 pettingzoo==1.28.0 farama-notifications==0.0.6
du -sh .whl

#!/usr/bin/env bash
# Configures and builds vlight (Release) into BUILD_DIR (default: build/). Idempotent.
# CMAKE_ARGS adds configure options; TARGETS limits what is built; JOBS sets parallelism.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${BUILD_DIR:-$root/build}"
jobs="${JOBS:-2}"
# shellcheck disable=SC2086
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-} >/dev/null
targets=()
for t in ${TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$build" -j"$jobs" "${targets[@]}"

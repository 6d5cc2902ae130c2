#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite (CTest, 2 jobs), then the unit
# tests again under AddressSanitizer + UndefinedBehaviorSanitizer (skip that stage with
# VLIGHT_NO_SANITIZERS=1).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh"
(cd "${BUILD_DIR:-$root/build}" && ctest --output-on-failure -j"${JOBS:-2}" "$@")

if [ "${VLIGHT_NO_SANITIZERS:-0}" != 1 ]; then
  echo "test.sh: unit tests under ASan + UBSan" >&2
  BUILD_DIR="$root/build-sanitize" TARGETS="lightfield_tests capture_tests interop_tests" \
    CMAKE_ARGS="-DCMAKE_BUILD_TYPE=RelWithDebInfo -DVLIGHT_SANITIZE=address,undefined -DVLIGHT_BUILD_BENCH=OFF" \
    bash "$root/scripts/build.sh"
  (cd "$root/build-sanitize" && ctest --output-on-failure -j"${JOBS:-2}" -L unit)
fi

#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test:
#   0. the formatting check (scripts/check-format.sh: every C++ file as .clang-format says);
#   1. the libFuzzer targets (clang, ASan + UBSan), a bounded number of inputs each (tests/fuzz);
#   2. the unit tests under ASan + UBSan (build-sanitize/);
#   3. lightfield's unit tests (the module with SIMD kernels) built without them,
#      -DVLIGHT_SIMD=OFF: the portable build of a non-x86 machine (build-portable/);
#   4. the whole suite, unit and integration, on the Release build (build/) - last, so that the
#      closing summary is the whole suite's.
# VLIGHT_NO_FUZZ=1 / VLIGHT_NO_SANITIZERS=1 / VLIGHT_NO_PORTABLE=1 skip stages 1 / 2 / 3.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
jobs="${JOBS:-2}"
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/check-format.sh"
bash "$root/scripts/build.sh"
# Leaks inside third-party libraries are suppressed (tests/lsan.supp); ours are not.
export LSAN_OPTIONS="suppressions=$root/tests/lsan.supp:print_suppressions=0"

if [ "${VLIGHT_NO_FUZZ:-0}" != 1 ] && command -v clang++ >/dev/null; then
  echo "test.sh: fuzz targets (clang, ASan + UBSan)" >&2
  CC=clang CXX=clang++ BUILD_DIR="$root/build-fuzz" TARGETS="fuzz_manifest fuzz_lp fuzz_pose_path fuzz_rti_model fuzz_osc fuzz_modes_input fuzz_exr" \
    CMAKE_ARGS="-DCMAKE_BUILD_TYPE=RelWithDebInfo -DVLIGHT_BUILD_FUZZ=ON -DVLIGHT_BUILD_TESTS=OFF -DVLIGHT_BUILD_BENCH=OFF -DVLIGHT_SANITIZE=address,undefined" \
    bash "$root/scripts/build.sh"
  (cd "$root/build-fuzz" && ctest --output-on-failure -L fuzz)
fi

if [ "${VLIGHT_NO_SANITIZERS:-0}" != 1 ]; then
  echo "test.sh: unit tests under ASan + UBSan" >&2
  BUILD_DIR="$root/build-sanitize" TARGETS="lightfield_tests capture_tests interop_tests viewer_tests modes_tests" \
    CMAKE_ARGS="-DCMAKE_BUILD_TYPE=RelWithDebInfo -DVLIGHT_SANITIZE=address,undefined -DVLIGHT_BUILD_BENCH=OFF" \
    bash "$root/scripts/build.sh"
  (cd "$root/build-sanitize" && ctest --output-on-failure -j"$jobs" -L unit)
fi

if [ "${VLIGHT_NO_PORTABLE:-0}" != 1 ]; then
  echo "test.sh: lightfield unit tests without the SIMD kernels (-DVLIGHT_SIMD=OFF)" >&2
  BUILD_DIR="$root/build-portable" TARGETS="lightfield_tests" \
    CMAKE_ARGS="-DVLIGHT_SIMD=OFF -DVLIGHT_BUILD_BENCH=OFF -DVLIGHT_BUILD_VIEWER=OFF" \
    bash "$root/scripts/build.sh"
  "$root/build-portable/tests/lightfield/lightfield_tests"
fi

# The viewer's window tests need an X display: without one, a private Xvfb server (Mesa's
# llvmpipe gives OpenGL 4.5 core), and VLIGHT_REQUIRE_DISPLAY=1 makes them fail, not skip, when
# they cannot open a window.
if [ -z "${DISPLAY:-}" ] && command -v Xvfb >/dev/null; then
  display_file="$(mktemp)"
  Xvfb -displayfd 3 -screen 0 2048x1280x24 -nolisten tcp -noreset 3>"$display_file" >/dev/null 2>&1 &
  xvfb_pid=$!
  trap 'kill "$xvfb_pid" 2>/dev/null || true; rm -f "$display_file"' EXIT
  for _ in $(seq 100); do [ -s "$display_file" ] && break; sleep 0.1; done
  [ -s "$display_file" ] || { echo "test.sh: Xvfb did not start" >&2; exit 1; }
  export DISPLAY=":$(head -n1 "$display_file")"
  echo "test.sh: Xvfb on $DISPLAY" >&2
fi
if [ -n "${DISPLAY:-}" ]; then export VLIGHT_REQUIRE_DISPLAY=1; fi

echo "test.sh: the whole suite" >&2
cd "${BUILD_DIR:-$root/build}"
ctest --output-on-failure -j"$jobs" "$@"

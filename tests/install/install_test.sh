#!/usr/bin/env bash
# install_test.sh BUILD SOURCE PYTHON: `cmake --install BUILD` into a temporary prefix; the C++
# consumer built against it with find_package(vlight) and run on a package the installed vlight
# synthesises; its link names libvlight.so and none of vlight's private dependencies; the Python
# module imported from the prefix (not the build tree) runs samples/relight_methods.py.
set -euo pipefail
build="$1" source="$2" python="$3"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
test -x "$prefix/bin/vlight"
test -f "$prefix/lib/cmake/vlight/vlightConfig.cmake"
test -f "$prefix/include/vlight/lightfield/relighter.h"
test -f "$prefix/lib/vlight/libvlight-oiio.so"

cmake -S "$source/samples/cpp_consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/consumer" -j2 >/dev/null
needed="$(readelf -d "$work/consumer/relight" | grep NEEDED)"
echo "$needed" | grep -q "libvlight.so" || { echo "relight does not link libvlight.so" >&2; exit 1; }
if echo "$needed" | grep -Eiq "flann|opencv|embree|tbb|OpenColorIO|OpenImageIO|OpenEXR|Imath|plplot|liblo|libpng|deflate|crypto|lz4|tinyobj"; then
  echo "a private dependency of vlight leaked into the consumer's link:" >&2
  echo "$needed" >&2
  exit 1
fi

"$prefix/bin/vlight" capture plan --preset naemura2002 -o "$work/plan.json" >/dev/null
"$prefix/bin/vlight" capture synth --plan "$work/plan.json" --size 80x60 -o "$work/s.vlight" -q >/dev/null
"$work/consumer/relight" "$work/s.vlight" "$work/frame.exr" 0.02 0.01 0.3
"$prefix/bin/vlight" render "$work/s.vlight" --pos 0.02,0.01,0.3 --cone 30 -o "$work/cli.exr" -q >/dev/null

site="$(find "$prefix/lib" -maxdepth 3 -type d -name site-packages | head -n1)"
test -n "$site" || { echo "no site-packages in the prefix" >&2; exit 1; }
module="$(find "$site" -name 'vlight*.so' | head -n1)"
loaded="$(ldd "$module" | awk '/libvlight\.so/ {print $3}')"
[ -n "$loaded" ] && [ "$(realpath "$loaded")" = "$(realpath "$prefix/lib/libvlight.so.0")" ] ||
  { echo "the installed module does not load the installed libvlight.so:" >&2; ldd "$module" >&2; exit 1; }
cd "$work"
PYTHONPATH="$site" "$python" -c "
import sys, vlight
assert vlight.__file__.startswith('$prefix'), vlight.__file__
import numpy as np
a, b = vlight.read_image('frame.exr'), vlight.read_image('cli.exr')
assert np.array_equal(a, b), 'the consumer and vlight render differ'
print('installed vlight', vlight.__version__, 'from', vlight.__file__)
"
PYTHONPATH="$site" "$python" "$source/samples/relight_methods.py" --package "$work/s.vlight" \
  --chart "$work/methods.png" --runs 3
test -s "$work/methods.png"
echo "install_test: ok"

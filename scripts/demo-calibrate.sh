#!/usr/bin/env bash
# A calibrated capture from synthetic photographs (issue 16): the sample scene with two black
# glossy spheres (samples/calibration_scene.json) photographed under the paper's 128 lights, the
# lights found from the spheres alone (capture calibrate), the photographs packaged with them
# (capture ingest --calibrate), and that package measured against one made with the true lights
# (leave-one-out, delaunay). Prints the figures and where everything is.
#
#   bash scripts/demo-calibrate.sh [--no-install] [--no-build] [--out DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
install=1 build=1 out="$root/out/calibrate"
while [ $# -gt 0 ]; do
  case "$1" in
    --no-install) install=0 ;;
    --no-build) build=0 ;;
    --out) out="$2"; shift ;;
    *) echo "demo-calibrate.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
[ "$install" = 1 ] && bash "$root/scripts/install-deps.sh"
[ "$build" = 1 ] && bash "$root/scripts/build.sh"
vlight="${VLIGHT:-${BUILD_DIR:-$root/build}/bin/vlight}"
mkdir -p "$out"

# The photographs: a synthetic package's images (scene-linear EXR), its manifest the truth.
"$vlight" capture plan --preset naemura2002 -o "$out/plan.json"
"$vlight" capture synth --scene "$root/samples/calibration_scene.json" --plan "$out/plan.json" \
  -o "$out/truth.vlight" -q
echo '{"width": 640, "height": 480, "fov_y_deg": 17.0}' > "$out/camera.json"
"$vlight" capture calibrate "$out/truth.vlight/images" --camera "$out/camera.json" \
  --sphere-radius 0.04 -o "$out/lights.csv" --draw "$out/check.png"
"$vlight" capture ingest "$out/truth.vlight/images" --calibrate --camera "$out/camera.json" \
  --sphere-radius 0.04 --colorspace linear -o "$out/calibrated.vlight" -q
echo
echo "leave-one-out, delaunay (8-bit sRGB dB): true lights, then calibrated"
"$vlight" eval "$out/truth.vlight" --methods delaunay -q | tail -n 1
"$vlight" eval "$out/calibrated.vlight" --methods delaunay -q | tail -n 1
echo
echo "lights:   $out/lights.csv (true: $out/plan.json)"
echo "check:    $out/check.png"
echo "packages: $out/truth.vlight, $out/calibrated.vlight"

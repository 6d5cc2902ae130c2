#!/usr/bin/env bash
# The main job on the embedded default: installs what is missing, builds, synthesises the sample
# dataset on the naemura2002 grid, prepares its flow fields, measures three methods against the
# scene's ground truth and keeps the best, relights the package with it along the sample
# flashlight path, and writes the frames and a contact sheet. Prints where everything is.
#
#   bash scripts/demo.sh [--no-install] [--no-build] [--size WxH] [--out DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
install=1 build=1 size="" out="$root/out/demo"
while [ $# -gt 0 ]; do
  case "$1" in
    --no-install) install=0 ;;
    --no-build) build=0 ;;
    --size) size="$2"; shift ;;
    --out) out="$2"; shift ;;
    *) echo "demo.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
[ "$install" = 1 ] && bash "$root/scripts/install-deps.sh"
[ "$build" = 1 ] && bash "$root/scripts/build.sh"
vlight="${VLIGHT:-${BUILD_DIR:-$root/build}/bin/vlight}"
mkdir -p "$out"

"$vlight" capture plan --preset naemura2002 -o "$out/plan.json" --draw "$out/plan.png"
"$vlight" capture synth --plan "$out/plan.json" ${size:+--size "$size"} -o "$out/sample.vlight"
"$vlight" prepare "$out/sample.vlight" --flow  # the flow method's fields (moving shadows)
"$vlight" check "$out/sample.vlight"
# Measure delaunay, nearfield and flow against the scene's ground truth and keep the best in the
# package; the render below uses it (t = 0.25).
"$vlight" eval "$out/sample.vlight" --truth-scene sample --methods delaunay,nearfield,flow --auto --save -q
"$vlight" render "$out/sample.vlight" --path "$root/samples/flashlight_path.csv" -o "$out/frames"

echo
echo "capture plan:  $out/plan.json (drawing $out/plan.png)"
echo "package:       $out/sample.vlight"
echo "frames:        $out/frames/frame_*.png"
echo "contact sheet: $out/frames/contact_sheet.png"

#!/usr/bin/env python3
"""Relighting methods compared from Python (README "vlight from Python").

Builds each method on the sample package without one captured light, renders that held-out
light with each, prints the PSNR against its photograph and the time per frame, and draws the
accuracy-against-speed chart with matplotlib:

    PYTHONPATH=build/python python3 samples/relight_methods.py --chart methods.png

Without --package it synthesises the sample package (the embedded scene, 128 lights) first.
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

import matplotlib

matplotlib.use("Agg")  # files only, no window
import matplotlib.pyplot as plt

import vlight


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--package", help="a package (default: synthesise the sample package)")
    ap.add_argument("--size", default="160x120", help="the synthesised package's size, WxH")
    ap.add_argument("--methods", default="nearest,delaunay,kernel:24",
                    help="comma-separated methods (vlight.methods())")
    ap.add_argument("--held-out", type=int, default=None,
                    help="the light held out (default: the one nearest the plane's centre)")
    ap.add_argument("--runs", type=int, default=9, help="timed frames per method")
    ap.add_argument("--chart", default="methods.png", help="the chart's PNG")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = args.package
        if path is None:
            path = os.path.join(tmp, "sample.vlight")
            vlight.synth(path, plan=vlight.plan(preset="naemura2002"), size=args.size)
        pkg = vlight.Package(path)
        lights = pkg.lights
        key = "direction" if pkg.domain["kind"] == "directional" else "position"
        held = args.held_out
        if held is None:  # the light nearest the middle: neighbours on every side
            held = min(range(len(lights)), key=lambda i: sum(c * c for c in lights[i][key][:2]))
        others = [i for i in range(len(lights)) if i != held]
        truth = pkg.image(held)
        pos = lights[held]["position"]
        if key == "direction":  # a directional package is lit from the centre's direction to pos
            pos = tuple(c + d for c, d in zip(pkg.domain["object_center"], lights[held]["direction"]))

        print(f"{pkg}: light {lights[held]['id']} held out")
        print(f"{'method':<14} {'sRGB8 dB':>9} {'linear dB':>10} {'ms/frame':>9}")
        results = []
        for method in args.methods.split(","):
            r = vlight.Relighter(pkg, method=method, ambient=0.0, lights=others)
            image, info = r.render(pos)
            frame = image.copy()
            times = []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                r.render(pos, out=frame)
                times.append(1000 * (time.perf_counter() - t0))
            q = vlight.compare(image, truth)
            ms = statistics.median(times)
            results.append((method, ms, q["psnr_srgb8_db"]))
            print(f"{method:<14} {q['psnr_srgb8_db']:9.2f} {q['psnr_linear_db']:10.2f} {ms:9.3f}")

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for method, ms, db in results:
        ax.scatter(ms, db, s=60)
        ax.annotate(method, (ms, db), textcoords="offset points", xytext=(6, 4))
    ax.set_xscale("log")
    ax.set_xlabel("ms per frame (log scale)")
    ax.set_ylabel("PSNR, dB (8-bit sRGB)")
    ax.set_title(f"{os.path.basename(path)}: light {held} held out")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.chart, dpi=100)
    print(f"chart: {args.chart}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except vlight.Error as e:  # a data error: the library's one-line message
        print(f"relight_methods: {e}", file=sys.stderr)
        sys.exit(1)

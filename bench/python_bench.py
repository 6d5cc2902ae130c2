#!/usr/bin/env python3
"""The Python module's calling overhead (issue 15): a frame rendered from Python against the same
relighter's C++ frame time, at 1920 x 1080 on the sample package.

    PYTHONPATH=build/python python3 bench/python_bench.py [--package P] [--methods a,b]

The C++ time is Relighter.time_native (Relighter::render into one reused image, no Python in
the loop); the Python times are render() returning a new array per frame (what a script does)
and render(out=...) into one reused array (the same work as C++). Medians of --runs frames after
warm-up, alternating the three so that a machine's drift affects all alike. Without --package
it synthesises the sample package at 1920 x 1080 into --cache (once; about a minute on 2 cores).
"""
import argparse
import os
import statistics
import tempfile
import time

import numpy as np

import vlight


def median_ms(fn, runs):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--package")
    ap.add_argument("--cache",
                    default=os.path.join(tempfile.gettempdir(), "vlight-bench", "sample-1080p.vlight"))
    ap.add_argument("--methods", default="nearest,delaunay,knn:4,kernel:24,ptm")
    ap.add_argument("--runs", type=int, default=60)
    args = ap.parse_args()
    path = args.package or args.cache
    if not args.package and not os.path.isdir(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        vlight.synth(path, plan=vlight.plan(preset="naemura2002"), size=(1920, 1080), progress=True)
    pkg = vlight.Package(path)
    pos = (0.03, -0.02, 0.35)  # between captured lights: a real blend
    print(f"{pkg}, {os.cpu_count()} cores, pos {pos}, cone 30, t = 0.25")
    print(f"{'method':<10} {'C++ ms':>8} {'render()':>9} {'ratio':>6} {'out=':>8} {'ratio':>6}")
    for method in args.methods.split(","):
        r = vlight.Relighter(pkg, method=method)
        buf = np.empty((pkg.size[1], pkg.size[0], 3), np.float32)
        for _ in range(5):  # warm-up: images read, buffers made
            r.render(pos, cone=30)
            r.render(pos, cone=30, out=buf)
        native, fresh, reused = [], [], []
        for _ in range(5):
            native.append(r.time_native(pos, cone=30, runs=max(1, args.runs // 5)))
            fresh.append(median_ms(lambda: r.render(pos, cone=30), max(1, args.runs // 5)))
            reused.append(median_ms(lambda: r.render(pos, cone=30, out=buf), max(1, args.runs // 5)))
        c, f, u = statistics.median(native), statistics.median(fresh), statistics.median(reused)
        print(f"{method:<10} {c:8.3f} {f:9.3f} {f / c:6.2f} {u:8.3f} {u / c:6.2f}")


if __name__ == "__main__":
    main()

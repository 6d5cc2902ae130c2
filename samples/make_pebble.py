#!/usr/bin/env python3
# A smooth glossy pebble (a bumpy ellipsoid) as an OBJ with vertex normals, for the
# single-glossy-object dome benchmark (issue 18). Units: metres, centred at the origin, its
# long axis along X; the rig places it with "translation".
import math
NU, NV = 72, 36
def pos(u, v):
    th, ph = 2 * math.pi * u, math.pi * v
    r = 1 + 0.12 * math.sin(3 * th) * math.sin(ph) ** 2 + 0.08 * math.cos(2 * ph)
    return (0.085 * r * math.sin(ph) * math.cos(th), 0.065 * r * math.sin(ph) * math.sin(th),
            0.05 * r * math.cos(ph))
def sub(a, b): return tuple(x - y for x, y in zip(a, b))
def cross(a, b): return (a[1]*b[2]-a[2]*b[1], a[2]*b[0]-a[0]*b[2], a[0]*b[1]-a[1]*b[0])
def norm(a):
    l = math.sqrt(sum(x * x for x in a)); return tuple(x / l for x in a)
lines = ["# a smooth glossy pebble: samples/make_pebble.py"]
verts = []
for j in range(NV + 1):
    for i in range(NU):
        verts.append(pos(i / NU, j / NV))
for j in range(NV + 1):
    for i in range(NU):
        p = verts[j * NU + i]
        lines.append("v %.6f %.6f %.6f" % p)
e = 1e-4
for j in range(NV + 1):
    for i in range(NU):
        u, v = i / NU, min(max(j / NV, e), 1 - e)
        du = sub(pos(u + e, v), pos(u - e, v)); dv = sub(pos(u, v + e), pos(u, v - e))
        n = norm(cross(du, dv))
        p = pos(u, v)
        if sum(a * b for a, b in zip(n, p)) < 0: n = tuple(-x for x in n)
        lines.append("vn %.5f %.5f %.5f" % n)
for j in range(NV):
    for i in range(NU):
        a, b = j * NU + i + 1, j * NU + (i + 1) % NU + 1
        c, d = (j + 1) * NU + (i + 1) % NU + 1, (j + 1) * NU + i + 1
        lines.append("f %d//%d %d//%d %d//%d" % (a, a, d, d, c, c))
        lines.append("f %d//%d %d//%d %d//%d" % (a, a, c, c, b, b))
open(__import__("os").path.join(__import__("os").path.dirname(__file__), "pebble.obj"), "w").write("\n".join(lines) + "\n")

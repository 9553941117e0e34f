"""Cost of the mesh's numbering: the frictionless dry dam break of dambreak.py (100 m x
20 m, to t = 5 s) on 81,920 triangles, numbered four ways, each run with `[mesh] renumber`
= "none", "rcm" and "hilbert":

* cross: ANUGA's rectangular cross mesh in ANUGA's own numbering (rectangle corners row
  by row, then the centre nodes; four triangles per rectangle), written by this script
  without ANUGA (the same nodes and triangles as `rectangular_cross_domain(320, 64)`);
* cross-shuffled: the same triangles with nodes and triangles in a seeded random order;
* gmsh: an unstructured Gmsh (frontal-Delaunay) mesh of the same channel with about as
  many triangles, in Gmsh's numbering;
* gmsh-shuffled: that mesh shuffled like the cross mesh.

CPU time is the whole process (user + sys, from `os.wait4`), as in dambreak.py; each point
is the median of --repeats runs. Not part of CI. Needs the release binary and, for the
Gmsh mesh, the `gmsh` package from PyPI:

    python3 -m venv target/peers/venv && target/peers/venv/bin/pip install gmsh
    cargo build --release -p debrisflow
    target/peers/venv/bin/python benches/peers/ordering.py --binary target/release/debrisflow

Prints a Markdown table of steps, CPU s, element-steps per CPU s and the ratio to the
structured cross mesh's time in its own numbering.
"""

import argparse
import os
import random
import statistics
import subprocess
import sys
import time

LENGTH_M, WIDTH_M = 100.0, 20.0
CROSS = (320, 64)  # rectangles along x, y: 4 * 320 * 64 = 81,920 triangles

SCENE = """# Ritter dam break (benches/peers/ordering.py): the numbering's cost.
name = "ordering_{label}_{renumber}"

[mesh]
file = "{mesh}"
renumber = "{renumber}"

[fluid]
rheology = "none"
density = 1000.0
h_min = 0.001
wall_slip = 1.0
courant = 0.5
gravity = 9.8

[[initial.region]]
polygon = [[-1.0, -1.0], [50.0, -1.0], [50.0, 21.0], [-1.0, 21.0]]
depth = 1.0

[run]
end_time = 5.0
output_interval = 5.0
precision = "f64"

[output]
vtk = false
png = false
asc = false
"""


def cross_mesh():
    """ANUGA's rectangular cross mesh of the channel, in ANUGA's numbering."""
    m, n = CROSS
    dx, dy = LENGTH_M / m, WIDTH_M / n
    pts = [(i * dx, j * dy) for i in range(m + 1) for j in range(n + 1)]
    tris = []
    for i in range(m):
        for j in range(n):
            v1, v2 = i * (n + 1) + j + 1, i * (n + 1) + j
            v3, v4 = (i + 1) * (n + 1) + j + 1, (i + 1) * (n + 1) + j
            x = (pts[v1][0] + pts[v2][0] + pts[v3][0] + pts[v4][0]) * 0.25
            y = (pts[v1][1] + pts[v2][1] + pts[v3][1] + pts[v4][1]) * 0.25
            v5 = len(pts)
            pts.append((x, y))
            tris += [(v2, v5, v1), (v4, v5, v2), (v3, v5, v4), (v1, v5, v3)]
    return pts, tris


def gmsh_mesh(target):
    """An unstructured frontal-Delaunay mesh of the channel with about `target` triangles."""
    import gmsh

    size = (4.0 * LENGTH_M * WIDTH_M / (3.0**0.5 * target)) ** 0.5
    for _ in range(6):
        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("channel")
        gmsh.model.occ.addRectangle(0, 0, 0, LENGTH_M, WIDTH_M)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        etypes, _, enodes = gmsh.model.mesh.getElements(2)
        gmsh.finalize()
        tri = [list(enodes[k]) for k, t in enumerate(etypes) if t == 2][0]
        count = len(tri) // 3
        if abs(count - target) <= 0.01 * target:
            break
        size *= (count / target) ** 0.5
    index = {int(t): k for k, t in enumerate(tags)}
    pts = [(coords[3 * k], coords[3 * k + 1]) for k in range(len(tags))]
    tris = [tuple(index[int(tri[3 * e + c])] for c in range(3)) for e in range(count)]
    # Only the nodes of triangles (Gmsh lists every node of the model).
    used = sorted({v for t in tris for v in t})
    new = {v: k for k, v in enumerate(used)}
    return [pts[v] for v in used], [tuple(new[v] for v in t) for t in tris]


def shuffled(pts, tris, seed):
    rng = random.Random(seed)
    order = list(range(len(pts)))
    rng.shuffle(order)  # order[k] = old node that becomes node k
    new = [0] * len(pts)
    for k, v in enumerate(order):
        new[v] = k
    t2 = [tuple(new[v] for v in t) for t in tris]
    rng.shuffle(t2)
    return [pts[v] for v in order], t2


def write_gmsh(path, pts, tris):
    with open(path, "w") as f:
        f.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n")
        f.write(f"$Nodes\n{len(pts)}\n")
        for i, (x, y) in enumerate(pts):
            f.write(f"{i + 1} {float(x)!r} {float(y)!r} 0\n")
        f.write(f"$EndNodes\n$Elements\n{len(tris)}\n")
        for k, (a, b, c) in enumerate(tris):
            f.write(f"{k + 1} 2 0 {a + 1} {b + 1} {c + 1}\n")
        f.write("$EndElements\n")


def run(binary, scene, out_dir):
    """(user + sys CPU s, steps) of one run."""
    log = out_dir + ".log"
    with open(log, "w") as f:
        p = subprocess.Popen([binary, "run", scene, "--out", out_dir, "--quiet"], stdout=f, stderr=f)
        _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    out = open(log).read()
    if p.returncode != 0:
        raise SystemExit(f"debrisflow failed:\n{out}")
    steps = int(out.split(" steps to ")[0].split()[-1])
    return ru.ru_utime + ru.ru_stime, steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--binary", required=True)
    ap.add_argument("--work", default="target/peers/ordering")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--meshes", default="cross,cross-shuffled,gmsh,gmsh-shuffled")
    ap.add_argument("--renumber", default="none,rcm,hilbert")
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    binary = os.path.abspath(a.binary)
    cross = cross_mesh()
    want = a.meshes.split(",")
    meshes = {"cross": cross}
    if "cross-shuffled" in want:
        meshes["cross-shuffled"] = shuffled(*cross, seed=20261216)
    if any(w.startswith("gmsh") for w in want):
        g = gmsh_mesh(len(cross[1]))
        meshes["gmsh"] = g
        meshes["gmsh-shuffled"] = shuffled(*g, seed=20261216)
    rows = []
    base = None
    for label in want:
        pts, tris = meshes[label]
        mesh = os.path.join(a.work, f"{label}.msh")
        write_gmsh(mesh, pts, tris)
        for renumber in a.renumber.split(","):
            scene = os.path.join(a.work, f"{label}_{renumber}.toml")
            with open(scene, "w") as f:
                f.write(SCENE.format(label=label, renumber=renumber, mesh=os.path.basename(mesh)))
            cpus, steps = [], 0
            for r in range(a.repeats):
                c, steps = run(binary, scene, os.path.join(a.work, f"out_{label}_{renumber}_{r}"))
                cpus.append(c)
            cpu = statistics.median(cpus)
            if base is None:
                base = cpu / (len(tris) * steps)
            per = cpu / (len(tris) * steps)
            rows.append((label, len(tris), renumber, steps, cpu, cpus, len(tris) * steps / cpu, per / base))
            print(f"{label} {renumber}: {cpus}", file=sys.stderr, flush=True)
    print("| mesh | triangles | renumber | steps | CPU s (median) | CPU s (runs) | element-steps per CPU s | cost per element-step / cross in its own order |")
    print("|---|---|---|---|---|---|---|---|")
    for label, nt, rn, steps, cpu, cpus, rate, rel in rows:
        runs = ", ".join(f"{c:.2f}" for c in cpus)
        print(f"| {label} | {nt:,} | {rn} | {steps} | {cpu:.2f} | {runs} | {rate:.2e} | {rel:.2f} |")
    print(f"\n{os.cpu_count()} logical CPUs, load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()

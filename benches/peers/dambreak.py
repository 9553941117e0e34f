#!/usr/bin/env python3
"""debrisflow against ANUGA on ANUGA's rectangular cross mesh: the frictionless dry dam
break (Ritter), relative L1 error of the depth against CPU time.

Run through `benches/peers/run.sh` (it makes the virtual environment and builds the
release binary); see docs/performance.md for what is measured and the results.

Problem: channel 100 m x 20 m, walls all round, flat frictionless bed, still water
1 m deep for x <= 50 m and a dry bed beyond, t = 0 to 5 s (neither wave reaches an end
wall). g = 9.8 m/s^2 (ANUGA's default) in both codes and in the exact solution.
Meshes: `anuga.rectangular_cross_domain(40, 8, 100 m, 20 m)` refined by 2 in each
direction, 1280 x 4^k triangles; each is exported to Gmsh 2.2 and read by debrisflow, so
both codes step the same triangles. The dam line x = 50 m is a grid line. ANUGA's
initial stage is set at the centroids (every triangle lies on one side of the dam);
debrisflow's nodes on the dam line start at 0.5 m (`--dam-line-depth`), the mean of the
two sides, which makes its lumped initial volume exactly the 1000 m^3 of the reservoir
(with 1 m there it is too large by a third of a cell column, dx/150 of the whole with
dx the cell length in m: an O(h) error that bounds debrisflow's L1 from below).

Error: L1 = sum_T A_T |hbar_T - hex_T| / sum_T A_T hex_T over the triangles T, with
  hex_T  the exact mean of Ritter's depth over T (integrated exactly: piecewise-cubic
         integrand, 2-point Gauss-Legendre between the breakpoints),
  hbar_T the code's mean depth over T: ANUGA's centroid value (its cell average), and
         for debrisflow the mean of the three nodal depths of nodes.csv (the exact mean
         of its piecewise-linear depth over T).
CPU time: process CPU time (user + sys). ANUGA: `time.process_time()` in a fresh worker
process around domain set-up and `evolve` (not the import of anuga). debrisflow: the
child's rusage from `os.wait4`, the whole process (reading the mesh and scene, the run,
writing nodes.csv and the other end-of-run tables).
"""

import argparse
import csv
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

G = 9.8  # gravity, m/s^2: ANUGA's default, given to debrisflow as `fluid.gravity`
LENGTH_M, WIDTH_M, DAM_X_M, DEPTH_L_M, END_S = 100.0, 20.0, 50.0, 1.0, 5.0
BASE = (40, 8)  # cross-mesh rectangles along x, y of the 1280-triangle mesh
ALGORITHMS = ("DE0", "DE1")


# --------------------------------------------------------------------------- exact


def ritter_depth(x, t):
    """Ritter's depth (m) at x (m) and t (s) > 0: dam at DAM_X_M, depth DEPTH_L_M, dry bed."""
    c0 = math.sqrt(G * DEPTH_L_M)
    xi = (np.asarray(x, dtype=float) - DAM_X_M) / t
    h = (2.0 * c0 - xi) ** 2 / (9.0 * G)
    h = np.where(xi <= -c0, DEPTH_L_M, h)
    return np.where(xi >= 2.0 * c0, 0.0, h)


def ritter_velocity(x, t):
    """Ritter's velocity (m/s) at x (m) and t (s) > 0: 2/3 (c0 + xi) in the fan, 0 outside."""
    c0 = math.sqrt(G * DEPTH_L_M)
    xi = (np.asarray(x, dtype=float) - DAM_X_M) / t
    u = 2.0 / 3.0 * (c0 + xi)
    return np.where((xi <= -c0) | (xi >= 2.0 * c0), 0.0, u)


def ritter_discharge(x, t):
    """Ritter's discharge per width h u (m^2/s)."""
    return ritter_depth(x, t) * ritter_velocity(x, t)


def exact_means(px, py, tri, t, field=ritter_depth, points=2):
    """Exact mean of a Ritter field (default the depth, m) over each triangle, and the
    triangle areas (m^2).

    The field depends on x only: the mean is (1/A) int f(x) w(x) dx with w the
    triangle's width across x, linear on each side of its middle vertex. Between the
    vertices' x and Ritter's two kinks the depth times w is a cubic polynomial, which
    2-point Gauss-Legendre integrates exactly (`points = 3` for the discharge, a quartic
    times w)."""
    X = px[tri]
    Y = py[tri]
    area = 0.5 * np.abs(
        (X[:, 1] - X[:, 0]) * (Y[:, 2] - Y[:, 0]) - (X[:, 2] - X[:, 0]) * (Y[:, 1] - Y[:, 0])
    )
    xs = np.sort(X, axis=1)
    x1, x2, x3 = xs[:, 0], xs[:, 1], xs[:, 2]
    wmax = 2.0 * area / (x3 - x1)
    c0 = math.sqrt(G * DEPTH_L_M)
    kinks = np.array([DAM_X_M - c0 * t, DAM_X_M + 2.0 * c0 * t])
    pts = np.concatenate(
        [xs, np.clip(np.broadcast_to(kinks, (len(x1), 2)), x1[:, None], x3[:, None])], axis=1
    )
    pts.sort(axis=1)

    def width(x):
        left = np.where(x2 > x1, wmax * (x - x1) / np.where(x2 > x1, x2 - x1, 1.0), wmax)
        right = np.where(x3 > x2, wmax * (x3 - x) / np.where(x3 > x2, x3 - x2, 1.0), wmax)
        return np.where(x <= x2, left, right)

    if points == 2:
        rule = ((-1.0 / math.sqrt(3.0), 1.0), (1.0 / math.sqrt(3.0), 1.0))
    else:
        r = math.sqrt(0.6)
        rule = ((-r, 5.0 / 9.0), (0.0, 8.0 / 9.0), (r, 5.0 / 9.0))
    total = np.zeros(len(x1))
    for k in range(pts.shape[1] - 1):
        a, b = pts[:, k], pts[:, k + 1]
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        for s, wq in rule:
            xq = mid + s * half
            total += wq * half * field(xq, t) * width(xq)
    return total / area, area


def rel_l1(hbar, hex_, area):
    return float(np.sum(area * np.abs(hbar - hex_)) / np.sum(area * hex_))


def smooth_mask(px, tri, t):
    """Triangles wholly inside the smooth part of the rarefaction: from 5 m past its head
    (the kink at x0 - c0 t) to 10 m short of the dry front (x0 + 2 c0 t)."""
    c0 = math.sqrt(G * DEPTH_L_M)
    lo, hi = DAM_X_M - c0 * t + 5.0, DAM_X_M + 2.0 * c0 * t - 10.0
    X = px[tri]
    return (X.min(axis=1) >= lo) & (X.max(axis=1) <= hi)


# --------------------------------------------------------------------------- meshes


def cross_domain(level):
    import anuga

    m, n = BASE[0] * 2**level, BASE[1] * 2**level
    return anuga.rectangular_cross_domain(m, n, len1=LENGTH_M, len2=WIDTH_M)


def export_gmsh(domain, path):
    """Writes the domain's nodes and triangles as Gmsh 2.2 ASCII (z = 0, no tags: walls)."""
    nodes = domain.get_nodes(absolute=True)
    tris = domain.get_triangles()
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        f.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n")
        f.write(f"$Nodes\n{len(nodes)}\n")
        for i, (x, y) in enumerate(nodes):
            f.write(f"{i + 1} {float(x)!r} {float(y)!r} 0\n")
        f.write(f"$EndNodes\n$Elements\n{len(tris)}\n")
        for k, (a, b, c) in enumerate(tris):
            f.write(f"{k + 1} 2 0 {a + 1} {b + 1} {c + 1}\n")
        f.write("$EndElements\n")
    os.replace(tmp, path)
    return nodes, tris


SCENE = """# Ritter dam break on ANUGA's cross mesh (benches/peers/dambreak.py).
name = "peers_dambreak_{ntri}"

[mesh]
file = "{mesh}"

# Frictionless, as ANUGA's friction 0: no bed friction is evaluated.
[fluid]
rheology = "none"
density = 1000.0
h_min = {h_min}
wall_slip = 1.0
{courant}gravity = {g}
{fluid_extra}

{initial}
[run]
end_time = {end}
output_interval = {end}
precision = "{precision}"

[output]
vtk = false
png = false
asc = false
"""

DAM_INITIAL = """[[initial.region]]
polygon = [[-1.0, -1.0], [{dam}, -1.0], [{dam}, 21.0], [-1.0, 21.0]]
depth = {depth}

# The nodes on the dam line (the nearest others are half a cell away).
[[initial.region]]
polygon = [[{dam_lo}, -1.0], [{dam_hi}, -1.0], [{dam_hi}, 21.0], [{dam_lo}, 21.0]]
depth = {dam_line_depth}
"""

# `--start T0`: Ritter's exact state at t = T0 at every node (nodal interpolation).
EXACT_INITIAL = """# Ritter's exact depth and velocity at t = {start} s at every node.
[initial]
nodes_csv = "{nodes_csv}"
"""


def write_exact_nodes(path, px, t0):
    """Ritter's exact nodal depth and velocity at t0 (s), as `initial.nodes_csv`."""
    h, u = ritter_depth(px, t0), ritter_velocity(px, t0)
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        f.write("node,h,u,v\n")
        for i in range(len(px)):
            f.write(f"{i},{float(h[i])!r},{float(u[i])!r},0\n")
    os.replace(tmp, path)


# --------------------------------------------------------------------------- runs


def run_debrisflow(binary, scene, out_dir):
    """Runs the binary; (user + sys CPU s, wall s, steps)."""
    log = out_dir + ".log"
    w0 = time.perf_counter()
    with open(log, "w") as f:
        p = subprocess.Popen([binary, "run", scene, "--out", out_dir, "--quiet"], stdout=f, stderr=f)
        _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - w0
    with open(log) as f:
        out = f.read()
    code = os.waitstatus_to_exitcode(status)
    p.returncode = code  # reaped by wait4 above
    if code != 0:
        raise SystemExit(f"debrisflow failed ({code}):\n{out}")
    steps = int(out.split(" steps to ")[0].split()[-1])
    return ru.ru_utime + ru.ru_stime, wall, steps


def nodal_means(out_dir, tris, n_nodes):
    """Mean of the three nodal depths per triangle from nodes.csv (node ids = mesh order)."""
    h = np.empty(n_nodes)
    with open(os.path.join(out_dir, "nodes.csv")) as f:
        r = csv.DictReader(f)
        for row in r:
            h[int(row["id"])] = float(row["h"])
    return h[tris].mean(axis=1)


def anuga_worker(level, alg, out_npy, start=0.0):
    """In a fresh process: set-up + evolve of one ANUGA run, timed by process_time. With
    `start` > 0 the run starts at t = start from the exact cell averages of Ritter's depth
    and discharge."""
    import anuga

    c0 = time.process_time()
    w0 = time.perf_counter()
    d = cross_domain(level)
    d.set_flow_algorithm(alg)
    assert abs(d.g - G) < 1e-12, f"ANUGA's g is {d.g}, the exact solution uses {G}"
    d.set_quantity("elevation", 0.0)
    d.set_quantity("friction", 0.0)
    if start > 0.0:
        nodes, tris = d.get_nodes(absolute=True), d.get_triangles()
        px, py = nodes[:, 0], nodes[:, 1]
        h0, _ = exact_means(px, py, tris, start)
        q0, _ = exact_means(px, py, tris, start, field=ritter_discharge, points=3)
        d.set_starttime(start)
        d.set_quantity("stage", numeric=h0, location="centroids")
        d.set_quantity("xmomentum", numeric=q0, location="centroids")
        d.set_quantity("ymomentum", 0.0)
    else:
        d.set_quantity(
            "stage", lambda x, y: np.where(x < DAM_X_M, DEPTH_L_M, 0.0), location="centroids"
        )
    reflective = anuga.Reflective_boundary(d)
    d.set_boundary({"left": reflective, "right": reflective, "top": reflective, "bottom": reflective})
    d.set_name(f"peers_{alg}_{level}")
    d.set_store(False)
    c1 = time.process_time()
    for _ in d.evolve(yieldstep=END_S, finaltime=END_S):
        pass
    c2 = time.process_time()
    wall = time.perf_counter() - w0
    assert abs(d.get_time() - END_S) < 1e-9, f"ANUGA stopped at t = {d.get_time()} s"
    np.save(out_npy, d.quantities["height"].centroid_values)
    print(
        json.dumps(
            {
                "cpu_s": c2 - c0,
                "setup_cpu_s": c1 - c0,
                "evolve_cpu_s": c2 - c1,
                "wall_s": wall,
                "steps": int(d.number_of_steps),
                "t": float(d.get_time()),
                "cfl": float(d.get_cfl()),
                "anuga": anuga.__version__,
            }
        )
    )


def run_anuga(level, alg, work, start=0.0):
    npy = os.path.join(work, f"anuga_{alg}_{level}.npy")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--anuga-worker", str(level), alg, npy,
         repr(start)],
        capture_output=True,
        text=True,
        env=env,
        cwd=work,
    )
    if p.returncode != 0:
        raise SystemExit(f"ANUGA {alg} failed:\n{p.stdout}\n{p.stderr}")
    info = json.loads(p.stdout.strip().splitlines()[-1])
    return info, np.load(npy)


# --------------------------------------------------------------------------- analysis


def interp_log(xs, ys, x):
    """log-log interpolation of y(x) through the points (xs, ys), sorted by x; beyond the
    ends the nearest segment is extended. Returns (y, extrapolated)."""
    pts = sorted(zip(xs, ys))
    lx = [math.log(p[0]) for p in pts]
    ly = [math.log(p[1]) for p in pts]
    lv = math.log(x)
    if len(pts) == 1:
        return pts[0][1], lv != lx[0]
    k = 0
    while k < len(lx) - 2 and lv > lx[k + 1]:
        k += 1
    s = (ly[k + 1] - ly[k]) / (lx[k + 1] - lx[k])
    return math.exp(ly[k] + s * (lv - lx[k])), not (lx[0] <= lv <= lx[-1])


def equal_error(df, peer):
    """debrisflow CPU / peer CPU at equal L1, at every L1 either code reached."""
    rows = []
    for l1 in sorted({r["l1"] for r in df} | {r["l1"] for r in peer}, reverse=True):
        c_df, x_df = interp_log([r["l1"] for r in df], [r["cpu_s"] for r in df], l1)
        c_pe, x_pe = interp_log([r["l1"] for r in peer], [r["cpu_s"] for r in peer], l1)
        rows.append((l1, c_df, c_pe, c_df / c_pe, x_df or x_pe))
    return rows


def orders(rows, key="l1"):
    """Observed order between consecutive meshes: log2(L1_coarse / L1_fine) (h halves)."""
    return [
        (a["triangles"], b["triangles"], math.log2(a[key] / b[key]))
        for a, b in zip(rows, rows[1:])
    ]


def markdown(results, cores_note):
    codes = sorted({r["code"] for r in results}, key=lambda c: (c != "debrisflow", c))
    by = {c: sorted([r for r in results if r["code"] == c], key=lambda r: r["triangles"]) for c in codes}
    s = [
        "| code | triangles | steps | CPU s (median) | runs | L1 | L1 smooth part | element-steps per CPU s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in codes:
        for r in by[c]:
            s.append(
                f"| {c} | {r['triangles']} | {r['steps']} | {r['cpu_s']:.3f} | {r['runs']} | "
                f"{r['l1']:.3e} | {r['l1_smooth']:.3e} | {r['triangles'] * r['steps'] / r['cpu_s']:.2e} |"
            )
    pairs = orders(by[codes[0]])
    if pairs:
        s.append("")
        s.append("Observed order (log2 of the L1 ratio between consecutive meshes; smooth = the")
        s.append("rarefaction from 5 m past its head to 10 m short of the front):")
        s.append("")
        s.append("| code | L1 | " + " | ".join(f"{a} -> {b}" for a, b, _ in pairs) + " |")
        s.append("|---|---|" + "---|" * len(pairs))
        for c in codes:
            for key, label in (("l1", "whole"), ("l1_smooth", "smooth")):
                s.append(
                    f"| {c} | {label} | "
                    + " | ".join(f"{o:.2f}" for _, _, o in orders(by[c], key))
                    + " |"
                )
    for peer in codes:
        if peer == "debrisflow" or "debrisflow" not in by:
            continue
        s.append("")
        s.append(f"Equal error against ANUGA {peer}: CPU time of each at the same L1 (log-log interpolation; * = extrapolated beyond one code's measured range):")
        s.append("")
        s.append(f"| L1 | debrisflow CPU s | {peer} CPU s | debrisflow / {peer} |")
        s.append("|---|---|---|---|")
        for l1, a, b, q, x in equal_error(by["debrisflow"], by[peer]):
            s.append(f"| {l1:.3e} | {a:.3g} | {b:.3g} | {q:.2f}{' *' if x else ''} |")
    s.append("")
    s.append(cores_note)
    return "\n".join(s) + "\n"


# --------------------------------------------------------------------------- main


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--anuga-worker":
        anuga_worker(int(sys.argv[2]), sys.argv[3], sys.argv[4], float(sys.argv[5]))
        return
    ap = argparse.ArgumentParser(description="debrisflow vs ANUGA, Ritter dam break")
    ap.add_argument("--binary", required=True, help="debrisflow release binary")
    ap.add_argument("--work", required=True, help="work directory (meshes, runs, results)")
    ap.add_argument("--levels", default="0,1,2,3", help="refinement levels k (1280 x 4^k triangles)")
    ap.add_argument("--large", action="store_true", help="add level 4 (327,680 triangles)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per point (median CPU)")
    ap.add_argument("--codes", default="debrisflow,DE0,DE1")
    ap.add_argument("--courant", type=float, default=None,
                    help="debrisflow Courant number (default: the scene's default numerics)")
    ap.add_argument("--h-min", type=float, default=1e-3, help="debrisflow h_min, m")
    ap.add_argument("--precision", default="f64")
    ap.add_argument(
        "--fluid",
        action="append",
        default=[],
        help="an extra `key = value` line of debrisflow's [fluid] table, e.g. "
        "'scheme = \"high-resolution\"' (repeatable)",
    )
    ap.add_argument(
        "--dam-line-depth",
        type=float,
        default=0.5 * DEPTH_L_M,
        help="debrisflow's initial depth at the nodes on the dam line, m (default: the mean "
        "of the two sides, which makes its lumped initial volume exact)",
    )
    ap.add_argument(
        "--peer-results",
        default=None,
        help="a results.csv of an earlier run (e.g. benches/peers/results.csv): its rows of "
        "codes not run now (ANUGA DE0, DE1) join the tables, so a debrisflow-only run is "
        "compared with the stored peer medians (CPU times then come from two sessions)",
    )
    ap.add_argument(
        "--start",
        type=float,
        default=0.0,
        help="start both codes at t = START s (0 < START < 5) from Ritter's exact state "
        "(debrisflow: nodal values; ANUGA: exact cell averages of depth and discharge) "
        "instead of from the dam at t = 0, so the error of the smooth part is the scheme's "
        "on smooth flow, not the imprint of the initial step",
    )
    a = ap.parse_args()
    if not 0.0 <= a.start < END_S:
        raise SystemExit(f"--start must lie in [0, {END_S}) s")
    if a.start > 0.0 and a.peer_results:
        raise SystemExit("--peer-results holds runs from the dam at t = 0: run the peers with --start too")
    a.work = os.path.abspath(a.work)
    a.binary = os.path.abspath(a.binary)
    levels = [int(k) for k in a.levels.split(",")]
    if a.large and 4 not in levels:
        levels.append(4)
    codes = a.codes.split(",")
    os.makedirs(a.work, exist_ok=True)
    results = []
    for level in levels:
        mesh = os.path.join(a.work, f"cross_{level}.msh")
        d = cross_domain(level)
        nodes, tris = export_gmsh(d, mesh)
        px, py = nodes[:, 0], nodes[:, 1]
        hex_, area = exact_means(px, py, tris, END_S)
        smooth = smooth_mask(px, tris, END_S)
        ntri = len(tris)
        dx = LENGTH_M / (BASE[0] * 2**level)
        # ANUGA's centroid order is its triangle order, the same as the exported mesh.
        for code in codes:
            cpus, walls = [], []
            for rep in range(a.repeats):
                if code == "debrisflow":
                    scene = os.path.join(a.work, f"cross_{level}.toml")
                    if a.start > 0.0:
                        nodes_csv = os.path.join(a.work, f"cross_{level}_start.csv")
                        write_exact_nodes(nodes_csv, px, a.start)
                        initial = EXACT_INITIAL.format(start=a.start, nodes_csv=nodes_csv)
                    else:
                        initial = DAM_INITIAL.format(
                            dam=DAM_X_M, depth=DEPTH_L_M, dam_lo=DAM_X_M - 0.25 * dx,
                            dam_hi=DAM_X_M + 0.25 * dx, dam_line_depth=a.dam_line_depth,
                        )
                    with open(scene, "w") as f:
                        f.write(
                            SCENE.format(
                                ntri=ntri, mesh=mesh, h_min=a.h_min,
                                courant="" if a.courant is None else f"courant = {a.courant}\n",
                                end=END_S - a.start, precision=a.precision, g=G,
                                initial=initial, fluid_extra="\n".join(a.fluid),
                            )
                        )
                    out = os.path.join(a.work, f"df_{level}")
                    cpu, wall, steps = run_debrisflow(a.binary, scene, out)
                    hbar = nodal_means(out, tris, len(nodes))
                    extra = {}
                else:
                    info, hbar = run_anuga(level, code, a.work, a.start)
                    cpu, wall, steps = info["cpu_s"], info["wall_s"], info["steps"]
                    extra = {k: info[k] for k in ("setup_cpu_s", "evolve_cpu_s", "cfl", "anuga")}
                cpus.append(cpu)
                walls.append(wall)
                l1 = rel_l1(hbar, hex_, area)
                l1s = rel_l1(hbar[smooth], hex_[smooth], area[smooth])
                print(
                    f"{code:10s} {ntri:7d} triangles run {rep + 1}: CPU {cpu:8.3f} s "
                    f"(wall {wall:7.3f} s), {steps} steps, L1 {l1:.4e} (smooth part {l1s:.4e})",
                    flush=True,
                )
            results.append(
                dict(
                    code=code, triangles=ntri, steps=steps, cpu_s=statistics.median(cpus),
                    cpu_all=" ".join(f"{c:.3f}" for c in cpus), wall_s=statistics.median(walls),
                    runs=a.repeats, l1=l1, l1_smooth=l1s, **extra,
                )
            )
    if a.peer_results:
        with open(a.peer_results) as f:
            for row in csv.DictReader(f):
                if row["code"] in codes or int(row["triangles"]) not in {
                    r["triangles"] for r in results
                }:
                    continue
                for k in ("triangles", "steps", "runs"):
                    row[k] = int(row[k])
                for k in ("cpu_s", "wall_s", "l1", "l1_smooth"):
                    row[k] = float(row[k])
                results.append(row)
    keys = ["code", "triangles", "steps", "cpu_s", "cpu_all", "wall_s", "runs", "l1", "l1_smooth",
            "setup_cpu_s", "evolve_cpu_s", "cfl", "anuga"]
    with open(os.path.join(a.work, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in results:
            w.writerow({k: r.get(k, "") for k in keys})
    note = (
        f"{os.cpu_count()} logical CPUs, load average {os.getloadavg()[0]:.1f} at the end; "
        f"debrisflow {a.precision}, Courant {a.courant or 'default'}, h_min {a.h_min} m, dam-line nodes "
        + (f"unused (both codes started from Ritter's exact state at t = {a.start} s)"
           if a.start > 0.0 else f"{a.dam_line_depth} m")
        + f"; CPU = median of {a.repeats} run(s)."
    )
    md = markdown(results, note)
    with open(os.path.join(a.work, "results.md"), "w") as f:
        f.write(md)
    print()
    print(md)
    print(f"wrote {os.path.join(a.work, 'results.csv')} and results.md")


if __name__ == "__main__":
    main()

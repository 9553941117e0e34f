#!/usr/bin/env python3
"""The part of the dam-break error that the initial state alone makes: the exact
evolution of debrisflow's P1 initial state, solved on a fine 1D grid, against Ritter at
t = 5 s, with the L1 of `dambreak.py` (relative, whole domain and its smooth part).

debrisflow starts the dam break of `dambreak.py` from nodal depths, the dam-line nodes at
the mean depth: its depth is a linear ramp from 1 m to 0 over one cell length dx across
the dam (on each cross-mesh triangle that touches the dam line the interpolant is linear
in x). Every characteristic of Ritter's fan leaves the dam at t = 0, so the ramp's
O(dx) offset is carried over the whole fan: this script measures that floor.

Usage: ramp_floor.py [N] [dx ...] (defaults 10000 fine cells and the cell lengths of the
four meshes, 2.5 1.25 0.625 0.3125 m; dx = 0 is the sharp step, i.e. the fine solver's own
error). Fine solver: finite volumes, HLL fluxes, minmod reconstruction, Heun (SSP-RK2),
Courant 0.45. Needs numpy (the peers' virtual environment has it).
"""

import math
import sys

import numpy as np

G, T, X0 = 9.8, 5.0, 50.0
C0 = math.sqrt(G)


def ritter(x, t):
    xi = (x - X0) / t
    h = (2 * C0 - xi) ** 2 / (9 * G)
    h = np.where(xi <= -C0, 1.0, h)
    return np.where(xi >= 2 * C0, 0.0, h)


def minmod(a, b):
    return np.where(a * b > 0, np.sign(a) * np.minimum(abs(a), abs(b)), 0.0)


def physical(h, q):
    u = np.where(h > 1e-12, q / np.maximum(h, 1e-12), 0.0)
    return q, q * u + 0.5 * G * h * h, u


def rhs(h, q, dx):
    hp, qp = np.pad(h, 2, mode="edge"), np.pad(q, 2, mode="edge")
    dh = minmod(hp[1:-1] - hp[:-2], hp[2:] - hp[1:-1])
    dq = minmod(qp[1:-1] - qp[:-2], qp[2:] - qp[1:-1])
    hc, qc = hp[1:-1], qp[1:-1]
    hl, ql = np.maximum(hc[:-1] + 0.5 * dh[:-1], 0), qc[:-1] + 0.5 * dq[:-1]
    hr, qr = np.maximum(hc[1:] - 0.5 * dh[1:], 0), qc[1:] - 0.5 * dq[1:]
    fhl, fql, ul = physical(hl, ql)
    fhr, fqr, ur = physical(hr, qr)
    cl, cr = np.sqrt(G * hl), np.sqrt(G * hr)
    sl = np.minimum(np.minimum(ul - cl, ur - cr), 0)
    sr = np.maximum(np.maximum(ul + cl, ur + cr), 0)
    d = np.where(sr - sl > 0, sr - sl, 1.0)
    fh = (sr * fhl - sl * fhr + sl * sr * (hr - hl)) / d
    fq = (sr * fql - sl * fqr + sl * sr * (qr - ql)) / d
    return -(fh[1:] - fh[:-1]) / dx, -(fq[1:] - fq[:-1]) / dx


def ramp_means(x, dx, w):
    """Cell means of the ramp 1 -> 0 over [X0 - w/2, X0 + w/2] (the step for w = 0)."""
    if w <= 0:
        return np.where(x < X0, 1.0, 0.0)
    lo = X0 - w / 2

    def integral(s):  # of the ramp from lo to s, plus s for s < lo
        r = s - lo
        return np.where(s <= lo, s, np.where(r >= w, lo + w / 2, lo + r - r * r / (2 * w)))

    return (integral(x + dx / 2) - integral(x - dx / 2)) / dx


def run(w, n):
    dx = 100.0 / n
    x = (np.arange(n) + 0.5) * dx
    h, q, t = ramp_means(x, dx, w), np.zeros(n), 0.0
    while t < T:
        u = np.where(h > 1e-8, q / np.maximum(h, 1e-8), 0)
        dt = min(0.45 * dx / np.max(abs(u) + np.sqrt(G * h)), T - t)
        r1 = rhs(h, q, dx)
        h1 = np.maximum(h + dt * r1[0], 0)
        q1 = np.where(h1 > 1e-8, q + dt * r1[1], 0)
        r2 = rhs(h1, q1, dx)
        h = np.maximum(0.5 * h + 0.5 * (h1 + dt * r2[0]), 0)
        q = np.where(h > 1e-8, 0.5 * q + 0.5 * (q1 + dt * r2[1]), 0)
        t += dt
    return x, h


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
    widths = [float(a) for a in sys.argv[2:]] or [2.5, 1.25, 0.625, 0.3125]
    lo, hi = X0 - C0 * T + 5.0, X0 + 2.0 * C0 * T - 10.0
    print(f"| ramp width dx, m | L1 | L1 smooth part |  ({n} fine cells)")
    print("|---|---|---|")
    for w in widths:
        x, h = run(w, n)
        he = ritter(x, T)
        m = (x >= lo) & (x <= hi)
        l1 = np.sum(abs(h - he)) / np.sum(he)
        l1s = np.sum(abs(h - he)[m]) / np.sum(he[m])
        print(f"| {w:g} | {l1:.3e} | {l1s:.3e} |", flush=True)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Whole-process CPU time of two debrisflow binaries on the same scene files, run
alternately (before, after, after, before, ...) so that both see the same load.

    python3 benches/peers/interleave.py BEFORE AFTER RUNS SCENE.toml...

For each scene: the median user + sys CPU time (`os.wait4` of the child: reading the
scene and mesh, the run, the end-of-run tables) of each binary over RUNS runs, and their
ratio before / after. The outputs go to a temporary directory per binary; compare them
separately (the digest each run prints, `diff -r`). See docs/performance.md.
"""

import os
import statistics
import subprocess
import sys
import tempfile


def cpu_s(binary, scene, out):
    """Runs `binary run scene --out out --quiet`; the child's user + sys CPU time, s."""
    with open(out + ".log", "w") as f:
        p = subprocess.Popen([binary, "run", scene, "--out", out, "--quiet"], stdout=f, stderr=f)
        _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4 above
    if p.returncode != 0:
        with open(out + ".log") as f:
            raise SystemExit(f"{binary} failed on {scene}:\n{f.read()}")
    return ru.ru_utime + ru.ru_stime


def main():
    if len(sys.argv) < 5:
        raise SystemExit(__doc__)
    before, after, runs, scenes = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
    work = tempfile.mkdtemp(prefix="interleave_")
    for scene in scenes:
        cpu = {"before": [], "after": []}
        for r in range(runs):
            pair = [("before", before), ("after", after)]
            for name, binary in pair if r % 2 == 0 else pair[::-1]:
                cpu[name].append(cpu_s(binary, scene, os.path.join(work, name)))
        b, a = statistics.median(cpu["before"]), statistics.median(cpu["after"])
        runs_b = " ".join(f"{c:.4f}" for c in cpu["before"])
        runs_a = " ".join(f"{c:.4f}" for c in cpu["after"])
        print(
            f"{scene}: before {b:.4f} s ({runs_b}), after {a:.4f} s ({runs_a}), "
            f"before/after {b / a:.3f}; load average {os.getloadavg()[0]:.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()

"""paired_summary.py FILE...: pool the per-run lines of intervals.py outputs (same variants) and compare every variant with the first.

Per variant: solved runs, mean time on the runs every variant solved, the ratio of means to
the first variant with a 95 % bootstrap interval (2,000 resamples of runs, seed 0), the median
per-run ratio, and replans per run."""
import re
import sys

import numpy as np

if __name__ == "__main__":
    rows = []
    for path in sys.argv[1:]:
        for line in open(path):
            if re.match(r"^\d+ \d+ ", line):
                parts = line.split(" | ")
                parts[0] = parts[0].split(" ", 2)[2]
                rows.append([p.split() for p in parts])
    labels = [p[0] for p in rows[0]]
    ok = np.array([[p[1] == "ok" for p in r] for r in rows])
    t = np.array([[float(p[2]) for p in r] for r in rows])
    replans = np.array([[int(p[3][2:]) for p in r] for r in rows])
    both = ok.all(axis=1)
    rng = np.random.default_rng(0)
    picks = rng.integers(0, both.sum(), (2000, both.sum()))
    base = t[both, 0]
    print(f"{len(rows)} runs, {both.sum()} solved by every variant")
    for i, label in enumerate(labels):
        ti = t[both, i]
        boot = ti[picks].mean(axis=1) / base[picks].mean(axis=1)
        lo, hi = np.percentile(boot, [2.5, 97.5])
        print(f"{label:10s} solved {ok[:, i].sum()}/{len(rows)}  mean {ti.mean():.3f} s  ratio {ti.mean() / base.mean():.3f} "
              f"({lo:.2f}-{hi:.2f})  median per-run ratio {np.median(ti / base):.2f}  replans {replans[:, i].mean():.1f}")

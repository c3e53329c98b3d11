"""Paired comparison of two rows of one ``lpo-planner bench`` run (its ``runs.csv``).

Prints each row's solved runs and, on the (problem, seed) runs both solved, the mean planning
times, their ratio with a 95 % paired bootstrap interval (2,000 resamples of the runs), and the
replans per run.

Usage:
    python benchmarks/models_ab/paired_rows.py RUNS.csv REFERENCE_ROW OTHER_ROW
"""

from __future__ import annotations

import csv
import sys

import numpy as np


def main(path: str, ref: str, other: str) -> None:
    runs = {(r["planner"], int(r["problem"]), int(r["seed"])): r for r in csv.DictReader(open(path))}
    keys = sorted({(p, s) for (_, p, s) in runs})
    solved = {row: {k for k in keys if runs.get((row, *k), {}).get("status") == "solved"} for row in (ref, other)}
    both = sorted(solved[ref] & solved[other])
    if not both:
        sys.exit("no run solved by both rows")
    t = {row: np.array([float(runs[(row, *k)]["planning_time_s"]) for k in both]) for row in (ref, other)}
    replans = {row: np.mean([int(runs[(row, *k)]["replans"]) for k in both]) for row in (ref, other)}
    boot = np.random.default_rng(0).integers(0, len(both), (2000, len(both)))
    lo, hi = np.percentile(t[other][boot].mean(1) / t[ref][boot].mean(1), [2.5, 97.5])
    print(f"solved {len(solved[ref])} ({ref}) and {len(solved[other])} ({other}) of {len(keys)}; on the {len(both)} "
          f"runs both solved: mean {t[ref].mean():.3f} against {t[other].mean():.3f} s, ratio "
          f"{t[other].mean() / t[ref].mean():.2f} (95 % paired bootstrap {lo:.2f}-{hi:.2f}); replans per run "
          f"{replans[ref]:.1f} against {replans[other]:.1f}")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])

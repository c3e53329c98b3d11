"""Cost of the validity head's Newton input: ``newton_iterates`` (all rows stepping together from
``STACKED_NEWTON_MIN_ROWS`` rows on) against ``project(..., max_iterations=STEPS)`` row by row,
on prior decodes: 1024 rows are one planner sampling batch, 1 row a tree extension's query.

Usage:
    python benchmarks/newton_input/speed.py [ROWS] [STEPS]
Prints microseconds per row and Newton step for each scenario (best of three repeats), and the
largest difference of the two results (radians).
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np
import torch

from lpo_planner.constraints import newton_iterates, project
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import SCENARIO_NAMES, load_scenario
from lpo_planner.planning.factory import DEFAULT_MODELS_ROOT


def main(rows: int, steps: int) -> None:
    torch.set_num_threads(1)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.machine())
    print(f"# {cpu}, {os.cpu_count()} cores, one torch thread; {rows} rows, {steps} steps")
    for name in SCENARIO_NAMES:
        scenario = load_scenario(name)
        con = scenario.constraint
        rng = np.random.default_rng(0)
        c = rng.uniform(con.condition_lower, con.condition_upper) if con.condition_dim else con.default_condition
        cvae = load_models(DEFAULT_MODELS_ROOT / name, scenario).cvae
        with torch.no_grad():  # prior decodes, what the planner's sampling batch holds
            z = torch.randn(rows, cvae.latent_dim, generator=torch.Generator().manual_seed(0))
            q_hat = cvae.decode(z, torch.as_tensor(np.tile(c, (rows, 1)), dtype=torch.float32)).double().numpy()
        best = {}
        for label, run in (("newton_iterates", lambda: newton_iterates(con, q_hat, c, steps)),
                           ("project", lambda: np.array([project(con, q, c, max_iterations=steps, validate=False).q
                                                         for q in q_hat]))):
            times, calls = [], max(1, 512 // rows)
            for _ in range(3):
                t0 = time.perf_counter()
                for _ in range(calls):
                    best[label] = run()
                times.append((time.perf_counter() - t0) / calls)
            best[label + "_us"] = min(times) / rows / steps * 1e6
        ours, theirs = best["newton_iterates_us"], best["project_us"]
        print(f"{name:24s} newton_iterates {ours:6.1f} us, project {theirs:6.1f} us per row and step "
              f"({theirs / ours:.1f}x); max difference {np.abs(best['newton_iterates'] - best['project']).max():.1e} rad")


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]) if a else 1024, int(a[1]) if len(a) > 1 else 2)

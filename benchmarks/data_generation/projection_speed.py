"""Stacked projections (``constraints.project_rows``) against ``project`` row by row, and one
scene's distance labels with and without the look-ahead (``data.generate``).

    python benchmarks/data_generation/projection_speed.py

Prints the machine, then per scenario: the time of 512 projections from uniform random starts
(the data generation's tolerance and step cap) row by row and stacked in groups of 128, 256 and
512 rows, ending with ``serial_below`` 16, 32 and 64; then the distance labels of two scenes
(seeds 3 and 11) with the projections row by row (the code before the look-ahead) and as
shipped; then those scenes' validity labels (``training.validity_labels``, the shipped CVAE) one
condition at a time (``CONDITIONS_AHEAD = 1``: the code before) and as shipped.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path
from unittest.mock import patch

import numpy as np
import torch

from lpo_planner.constraints import project, project_rows
from lpo_planner.data import generate as gen
from lpo_planner.networks.bundle import load_network
from lpo_planner.scenarios import load_scenario
from lpo_planner.scene import make_problem
from lpo_planner.training import validity_labels as vl

MODELS = Path(__file__).resolve().parents[2] / "models"


def _row_by_row(scenario, q0, c):
    return [gen._project(scenario, a, b) for a, b in zip(q0, c)]


def main() -> None:
    torch.set_num_threads(1)
    print(f"# {platform.processor() or platform.machine()}, {len(__import__('os').sched_getaffinity(0))} cores, one thread")
    for name in ("panda_orientation", "panda_dual", "panda_dual_orientation"):
        scenario = load_scenario(name)
        con, steps = scenario.constraint, gen.max_iterations(name)
        rng = np.random.default_rng(1)
        c = gen._random_conditions(scenario, rng, 512)
        q0 = scenario.robot.random_configurations(rng, 512)
        t = time.perf_counter()
        rows = [project(con, a, b, gen.TOLERANCE, steps, validate=False) for a, b in zip(q0, c)]
        serial = time.perf_counter() - t
        iterations = np.percentile([r.iterations for r in rows], [50, 90, 97])
        print(f"{name}: 512 projections row by row {serial * 1e3:.0f} ms; Newton steps p50/p90/p97 {iterations}")
        for group in (128, 256, 512):
            line = []
            for serial_below in (16, 32, 64):
                t = time.perf_counter()
                for k in range(0, 512, group):
                    project_rows(con, q0[k:k + group], c[k:k + group], gen.TOLERANCE, steps, serial_below)
                line.append(f"serial_below {serial_below}: {serial / (time.perf_counter() - t):.2f}x")
            print(f"  stacked, {group} rows a call: " + ", ".join(line))
        for seed in (3, 11):
            sdf = make_problem(scenario, seed).scene.sdf
            times = {}
            for label, many in (("row by row", _row_by_row), ("look-ahead", gen._project_many)):
                with patch.object(gen, "_project_many", many):
                    t = time.perf_counter()
                    labels = gen.sample_distance_labels(scenario, sdf, np.random.default_rng([1, seed, 1001]))
                    times[label] = time.perf_counter() - t
            a, b = times.values()
            print(f"  scene seed {seed}: distance labels ({labels.attempts} projections) row by row {a:.2f} s, "
                  f"look-ahead {b:.2f} s ({a / b:.2f}x)")
        cvae = load_network(MODELS / name, "cvae", scenario).eval()
        for seed in (3, 11):
            boxes = make_problem(scenario, seed).scene.boxes
            times = {}
            for ahead in (1, vl.CONDITIONS_AHEAD):
                with patch.object(vl, "CONDITIONS_AHEAD", ahead):
                    t = time.perf_counter()
                    vl.scene_validity_labels(scenario, cvae, boxes, np.random.default_rng([seed, 7331]))
                    times[ahead] = time.perf_counter() - t
            a, b = times.values()
            print(f"  scene seed {seed}: validity labels one condition at a time {a:.2f} s, "
                  f"{vl.CONDITIONS_AHEAD} ahead {b:.2f} s ({a / b:.2f}x)")


if __name__ == "__main__":
    main()

"""clearance_speed.py: one configuration's envelope clearance and its gradient, Pinocchio (``clearance.py``) against torch autograd.

Per scenario, at the first committed problem's start in an SDF of one box: the best of 5
rounds of 200 calls, microseconds per call, one torch thread."""
import time

import numpy as np
import torch

from lpo_planner.clearance import EnvelopeClearance
from lpo_planner.geometry import Box
from lpo_planner.grid import voxelize_boxes
from lpo_planner.problems import load_problem_set
from lpo_planner.scenarios import SCENARIO_NAMES, load_scenario
from lpo_planner.sdf import SignedDistanceField


def best_us(fn, rounds: int = 5, calls: int = 200) -> float:
    for _ in range(5):
        fn()
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t) / calls)
    return min(times) * 1e6


if __name__ == "__main__":
    torch.set_num_threads(1)
    for name in SCENARIO_NAMES:
        s = load_scenario(name)
        middle = (s.grid.origin_m + s.grid.max_corner_m) / 2
        sdf = SignedDistanceField.from_occupancy(voxelize_boxes([Box(middle, np.full(3, 0.2))], s.grid), s.grid)
        problems = load_problem_set(name)
        q, c = problems.starts[0], np.asarray(problems.conditions[0]).reshape(1, -1)
        clearance = EnvelopeClearance(s, c[0])

        def torch_call():
            qt = torch.as_tensor(q[None], dtype=torch.float64).requires_grad_(True)
            centres, radii = s.envelope_torch(qt, c)
            torch.autograd.grad(sdf.envelope_min_distance_torch(centres, radii).sum(), qt)

        pin_us, torch_us = best_us(lambda: clearance(q, sdf)), best_us(torch_call)
        print(f"{name:24s} Pinocchio {pin_us:6.0f} us   torch {torch_us:6.0f} us   ratio {torch_us / pin_us:.1f}", flush=True)

"""How far past its time limit a failed LCBiRRT-LPO (5) search returns (shipped models).

Usage: python benchmarks/overrun.py SCENARIO LIMIT_S N_PROBLEMS   (problems 0..N-1, seed 0)
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario


def main(name: str, limit_s: float, n: int) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(name)
    problems = load_problem_set(name)
    over = []
    for k in range(n):
        problem = load_problem(scenario, k, problems)
        planner = planner_for_problem("lcbirrt_lpo", scenario, problem, None)
        result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=limit_s, seed=0)
        if not result.success:
            over.append(result.planning_time_s - limit_s)
    print(f"{name}, limit {limit_s} s, problems 0-{n - 1}: {len(over)} timed out; past the limit by at most "
          f"{max(over, default=0.0) * 1e3:.0f} ms, mean {np.mean(over) * 1e3 if over else 0.0:.0f} ms")


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]))

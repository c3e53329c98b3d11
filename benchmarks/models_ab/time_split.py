"""time_split.py FIRST LAST ROOT...: where LCBiRRT-LPO (5)'s time goes on panda_dual problems FIRST-LAST, seeds 0-1, 5 s.

Per models root (the parent of panda_dual/; "" = shipped), means over the solved runs: planning,
setup, search, exact-check and shortcut time (s), iterations, tree nodes (both trees), replans
and path length (rad). One torch thread."""
import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario

if __name__ == "__main__":
    torch.set_num_threads(1)
    sc = load_scenario("panda_dual")
    ps = load_problem_set("panda_dual")
    first, last = int(sys.argv[1]), int(sys.argv[2])
    for root in sys.argv[3:]:
        rows = []
        for k in range(first, last + 1):
            pr = load_problem(sc, k, ps)
            pl = planner_for_problem("lcbirrt_lpo", sc, pr, Path(root) if root else None, interval=5)
            for seed in (0, 1):
                r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=5.0, seed=seed)
                if r.success:
                    rows.append((r.planning_time_s, r.setup_time_s, r.search_time_s, r.check_time_s, r.shortcut_time_s,
                                 r.iterations, sum(r.tree_sizes), r.replans, r.path_length_rad))
        m = np.mean(rows, axis=0)
        print(f"{root or 'shipped'}: {len(rows)} solved; planning {m[0]:.3f}, setup {m[1]:.3f}, search {m[2]:.3f}, "
              f"check {m[3]:.3f}, shortcut {m[4]:.3f} s; iterations {m[5]:.0f}, tree nodes {m[6]:.0f}, "
              f"replans {m[7]:.1f}, path {m[8]:.2f} rad", flush=True)

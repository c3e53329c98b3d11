"""fbpair.py scenario planner limit fb probs... : fallback fb; where it triggers, also fallback 0 (paired)."""
import sys
import numpy as np, torch
torch.set_num_threads(1)
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario
scen, planner, limit, fb = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
sc = load_scenario(scen); ps = load_problem_set(scen)
A, B = [], []
for k in [int(a) for a in sys.argv[5:]]:
    pr = load_problem(sc, k, ps)
    pl = planner_for_problem(planner, sc, pr, None, fallback_replans=fb)
    r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=limit, seed=0)
    line = f"{k} fb{fb} {r.status.value} {r.planning_time_s:.2f} replans {r.replans} fallback {r.fallback}"
    if r.fallback:
        pl0 = planner_for_problem(planner, sc, pr, None, fallback_replans=0)
        r0 = pl0.plan(pr.start, pr.goal, pr.condition, time_limit_s=limit, seed=0)
        line += f" | fb0 {r0.status.value} {r0.planning_time_s:.2f} replans {r0.replans}"
    else:
        r0 = r
    A.append((r.success, r.planning_time_s)); B.append((r0.success, r0.planning_time_s))
    print(line, flush=True)
a, b = np.array(A), np.array(B)
both = (a[:, 0] > 0) & (b[:, 0] > 0)
print(f"SUMMARY {scen} {planner} fb{fb}: solved {int(a[:,0].sum())} (fb0 {int(b[:,0].sum())}) of {len(a)}; "
      f"mean over solved {a[a[:,0]>0,1].mean():.3f} (fb0 {b[b[:,0]>0,1].mean():.3f}); "
      f"mean over both-solved ({both.sum()}) {a[both,1].mean():.3f} vs {b[both,1].mean():.3f}; "
      f"mean incl. timeouts {a[:,1].mean():.3f} vs {b[:,1].mean():.3f}")

"""edges_by_length.py SCEN MODELS_ROOT|- LIMIT SEEDS PROBLEMS...: edge checks by joint-space length: count, valid share, time."""
import sys, time
from pathlib import Path
import numpy as np
import torch; torch.set_num_threads(1)
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.planning.lcbirrt import LCBiRRT
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario
rec = []
orig = LCBiRRT._edge_result
def patched(self, a, b, ctx):
    t = time.perf_counter(); r = orig(self, a, b, ctx)
    rec.append((float(np.linalg.norm(b - a)), bool(r.valid), time.perf_counter() - t)); return r
LCBiRRT._edge_result = patched
scen, root, limit, seeds = sys.argv[1], sys.argv[2], float(sys.argv[3]), [int(s) for s in sys.argv[4].split(",")]
sc = load_scenario(scen); ps = load_problem_set(scen)
for k in [int(a) for a in sys.argv[5:]]:
    pr = load_problem(sc, k, ps)
    for s in seeds:
        pl = planner_for_problem("lcbirrt_lpo", sc, pr, None if root == "-" else Path(root), interval=5)
        r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=limit, seed=s)
a = np.array(rec)
print(f"{len(a)} edge checks, {a[:,2].sum():.2f} s")
for lo, hi in [(0, .25), (.25, .5), (.5, 1), (1, 2), (2, 4), (4, 99)]:
    m = (a[:,0] >= lo) & (a[:,0] < hi)
    if m.any(): print(f"length {lo}-{hi} rad: {m.sum():5d} checks, valid {a[m,1].mean()*100:5.1f} %, time {a[m,2].sum():6.2f} s ({a[m,2].mean()*1000:.1f} ms each)")

"""intervals.py SCENARIO LIMIT SEEDS VARIANTS-JSON PROBLEMS...: variants planned back to back per problem and seed (paired).

A variant is [label, planner, options] or [label, planner, options, models root (the parent of SCENARIO/)]."""
import sys, json, collections
from pathlib import Path
import numpy as np, torch
torch.set_num_threads(1)
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario
scen, limit, seeds, variants = sys.argv[1], float(sys.argv[2]), [int(s) for s in sys.argv[3].split(",")], json.loads(sys.argv[4])
probs = [int(a) for a in sys.argv[5:]]
sc = load_scenario(scen); ps = load_problem_set(scen)
res = collections.defaultdict(list); extra = collections.defaultdict(list)
for k in probs:
    pr = load_problem(sc, k, ps)
    for s in seeds:
        row = []
        for label, planner, opts, *models in variants:
            pl = planner_for_problem(planner, sc, pr, Path(models[0]) if models else None, **opts)
            r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=limit, seed=s)
            res[label].append((r.success, r.planning_time_s)); extra[label].append((r.replans, r.moved_waypoints, r.check_time_s))
            row.append(f"{label} {'ok' if r.success else 'NO'} {r.planning_time_s:.2f} rp{r.replans}")
        print(k, s, " | ".join(row), flush=True)
base = variants[0][0]
both = np.all([[ok for ok, _ in res[v[0]]] for v in variants], axis=0)
for label, *_ in variants:
    a = np.array(res[label]); e = np.array(extra[label])
    print(f"{label:12s} solved {int(a[:,0].sum())}/{len(a)} mean(common {both.sum()}) {a[both,1].mean():.3f} median {np.median(a[both,1]):.3f} "
          f"ratio/{base} {a[both,1].mean()/np.array(res[base])[both,1].mean():.3f} replans {e[:,0].mean():.1f} moves {e[:,1].mean():.1f} check {e[:,2].mean():.3f}")

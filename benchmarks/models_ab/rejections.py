"""rejections.py MODELS_ROOT OPTIONS-JSON PROBLEM...: why LCBiRRT-LPO (5) rejects nodes and edges on panda_dual (seed 0, 5 s, no fallback).

Counts decoded nodes by outcome (projection failed, collides, ok) and geodesic edge checks (ok, failed), and the
largest joint change of each checked edge (rad). MODELS_ROOT "" = shipped."""
import sys, json, collections
from pathlib import Path
import numpy as np, torch
torch.set_num_threads(1)
from lpo_planner.planning import lcbirrt
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario

if __name__ == "__main__":
    root = sys.argv[1] or None
    opts = json.loads(sys.argv[2]); probs = [int(a) for a in sys.argv[3:]]
    sc = load_scenario("panda_dual"); ps = load_problem_set("panda_dual")
    cnt = collections.Counter(); elen = []
    orig_edge = lcbirrt.LCBiRRT._edge_result
    def proj(self, q_hat, ctx):  # LCBiRRT._project_checked, counting why a node fails
        q, ok = ctx.project(q_hat)
        if not ok: cnt["node_projection_failed"] += 1; return None
        if not ctx.checker.is_valid(q): cnt["node_collides"] += 1; return None
        cnt["node_ok"] += 1; return q
    def edge(self, a, b, ctx):
        r = orig_edge(self, a, b, ctx)
        elen.append(float(np.abs(b - a).max()))
        cnt["edge_ok" if r.valid else "edge_failed"] += 1
        return r
    lcbirrt.LCBiRRT._project_checked = proj
    lcbirrt.LCBiRRT._edge_result = edge
    rp = 0; t = 0
    for k in probs:
        pr = load_problem(sc, k, ps)
        pl = planner_for_problem("lcbirrt_lpo", sc, pr, Path(root) if root else None, fallback_replans=0, **opts)
        r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=5, seed=0)
        rp += r.replans; t += r.planning_time_s
    print(root or "shipped", opts, dict(cnt), "replans", rp, "time", round(t, 2), "edge max-joint median", np.median(elen), "p90", np.percentile(elen, 90))

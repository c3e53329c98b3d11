"""prior_coverage.py MODELS_ROOT PROBLEM...: how the planner's validity network fares on prior decodes of a problem's scene.

Per panda_dual problem: 400 z ~ N(0, I) (seed 0), the planner's own (numpy) validity probability,
and the exact label (decode, project with 500 Newton steps, limits, Coal with the scene's boxes).
Prints the share of valid decodes, the accuracy at 0.5, the share the network accepts and how
many of those are valid (the precision the planner's trees see), and why the invalid ones are
invalid (projection failed, joint limits, self collision, fixed objects, the scene's boxes).
MODELS_ROOT "" = shipped."""
import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import project
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario

if __name__ == "__main__":
    torch.set_num_threads(1)
    root = sys.argv[1] or None
    sc = load_scenario("panda_dual")
    ps = load_problem_set("panda_dual")
    for k in [int(a) for a in sys.argv[2:]]:
        pr = load_problem(sc, k, ps)
        pl = planner_for_problem("lcbirrt_lpo", sc, pr, Path(root) if root else None)
        pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=0.05, seed=0)  # binds the models to the scene
        bound = pl._bound
        z = np.random.default_rng(0).standard_normal((400, pl._latent_dim))
        accepted = bound.valid_probability(z) > 0.5
        checkers = {"self": sc.collision_checker(pr.condition, include_fixed=False),
                    "fixed": sc.collision_checker(pr.condition),
                    "boxes": sc.collision_checker(pr.condition, pr.scene.boxes)}
        causes = dict.fromkeys(["projection", "limits", *checkers], 0)
        truth = []
        for q0 in bound.decode(z):
            r = project(sc.constraint, q0, pr.condition, tolerance=1e-4, max_iterations=500, validate=False)
            cause = "projection" if not r.converged else "limits" if not sc.robot.within_limits(r.q) else next(
                (name for name, checker in checkers.items() if not checker.is_valid(r.q)), None)
            if cause is not None:
                causes[cause] += 1
            truth.append(cause is None)
        truth = np.array(truth)
        precision = f"{truth[accepted].mean():.3f}" if accepted.any() else "-"
        print(f"{root or 'shipped'} problem {k}: valid {truth.mean():.3f} accuracy {(accepted == truth).mean():.3f} "
              f"accepted {accepted.mean():.3f} valid among accepted {precision} "
              f"invalid: {causes}", flush=True)

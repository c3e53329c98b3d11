"""The demonstration behind ``make demo``: what the code can do so far, shown honestly.

No planner exists yet (they come with the planners issue), so the demo runs the non-learned core
end to end in every scenario: a scene with random boxes, its voxel grid and signed distance
field, on-manifold configurations found by projection (paper eq. 1), exact Coal checks against
the sphere-envelope distance the networks will learn, and the discrete geodesic between two
valid configurations (which the planners must route around when it collides).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from .constraints import project
from .geodesic import motion_valid
from .geometry import Box
from .grid import voxelize_boxes
from .scenarios import SCENARIO_NAMES, load_scenario
from .sdf import SignedDistanceField


def _scene_boxes(scenario, rng: np.random.Generator, n: int = 3) -> list[Box]:
    lo, hi = scenario.grid.origin_m, scenario.grid.max_corner_m
    return [
        Box(center_m=lo + (hi - lo) * rng.uniform(0.3, 0.7, 3), size_m=rng.uniform(0.05, 0.2, 3))
        for _ in range(n)
    ]


def demo_scenario(name: str, seed: int) -> None:
    """Print one scenario's walk-through."""
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    s = load_scenario(name)
    c = s.constraint.default_condition if s.condition_dim == 0 else rng.uniform(
        s.constraint.condition_lower, s.constraint.condition_upper)
    boxes = _scene_boxes(s, rng)
    occupancy = voxelize_boxes(list(s.fixed_boxes) + boxes, s.grid)
    sdf = SignedDistanceField.from_occupancy(occupancy, s.grid)
    checker = s.collision_checker(c, boxes)
    print(f"\n== {name}: {s.robot.nq} joints, {s.constraint.dim} constraint rows, c = {np.round(c, 3).tolist()}")
    print(f"   scene: {len(s.fixed_boxes)} fixed + {len(boxes)} random boxes -> {int(occupancy.sum())} of "
          f"{occupancy.size} cells occupied; SDF range [{sdf.values_m.min():+.3f}, {sdf.values_m.max():+.3f}] m")
    samples, converged, valid = 200, [], []
    t1 = time.perf_counter()
    for q in s.robot.random_configurations(rng, samples):
        res = project(s.constraint, q, c)
        if res.converged:
            converged.append(res.q)
            if checker.is_valid(res.q):
                valid.append(res.q)
    dt = (time.perf_counter() - t1) / samples
    print(f"   projection: {len(converged)}/{samples} uniform random starts reach the manifold "
          f"(||h|| <= 1e-4, within limits), {dt * 1e3:.2f} ms each with the Coal check; {len(valid)} collision-free")
    if len(converged) >= 2:
        qs = np.array(converged)
        centres, radii = s.envelope_torch(torch.tensor(qs), np.tile(c, (len(qs), 1)))
        d = sdf.envelope_min_distance(centres.numpy(), radii.numpy())
        coal = np.array([checker.in_collision_with_environment(q) for q in qs])
        print(f"   envelope distance: {int((d < 0).sum())} of {len(qs)} manifold samples have d_min < 0; "
              f"Coal finds {int(coal.sum())} in collision, all caught by the envelope: {bool(np.all(d[coal] < 0))}")
    if len(valid) >= 2:
        a, b = valid[0], valid[-1]
        result = motion_valid(checker, lambda q: (lambda r: (r.q, r.converged))(
            project(s.constraint, q, c, validate=False)), a, b)
        print(f"   direct geodesic between two valid samples ({np.linalg.norm(b - a):.2f} rad apart): "
              f"{'valid' if result.valid else 'invalid'} ({result.reason}, {len(result.waypoints)} waypoints checked)")
    print(f"   done in {time.perf_counter() - t0:.1f} s")


def demo_planning(seed: int) -> None:
    """Plan committed benchmark problems with the planners that exist, verified."""
    from .networks.bundle import ModelError
    from .planning.factory import planner_for_problem
    from .problems import load_problem

    print("\n== planning committed benchmark problems (30 s limit, every path verified by Coal)")
    for name, k in (("panda_orientation", 3), ("panda_dual", 0)):
        s = load_scenario(name)
        problem = load_problem(s, k)
        for planner_name in ("cbirrt2", "lcbirrt", "lcbirrt_lpo"):
            try:
                planner = planner_for_problem(planner_name, s, problem)
            except ModelError as exc:
                print(f"   {name} problem {k}, {planner_name:12s}: skipped, no shipped model ({exc})")
                continue
            r = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30.0, seed=seed)
            line = (f"   {name} problem {k}, {planner_name:12s}: {r.status.name:9s} planning {r.planning_time_s:6.2f} s "
                    f"(search {r.search_time_s:.2f}, check {r.check_time_s:.2f})")
            if r.success:
                line += (f", {len(r.path)} waypoints, {r.path_length_rad:.2f} rad, "
                         f"trajectory {r.trajectory.times_s[-1]:.2f} s, replans {r.replans}, moved {r.moved_waypoints}")
            print(line)


def run_demo(seed: int = 0) -> int:
    """Run every scenario's walk-through, then plan; returns the process exit code."""
    print("lpo_planner demo: the core (robots, constraints, Coal, SDF) in the paper's three scenarios, then planning.")
    print("The ROS node is not built yet; this shows what exists, measured live.")
    for name in SCENARIO_NAMES:
        demo_scenario(name, seed)
    demo_planning(seed)
    return 0

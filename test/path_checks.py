"""Independent path verification shared by the planner tests (no planner code is used)."""

import numpy as np

MAX_STEP_RAD = 0.05 * 1.1


def independent_check(scenario, problem, path):
    """Re-verify a path: endpoints, step size, ||h||, limits and a fresh Coal checker."""
    robot, con, c = scenario.robot, scenario.constraint, problem.condition
    path = np.asarray(path)
    assert path.ndim == 2 and path.shape[1] == robot.nq and len(path) >= 2
    assert np.array_equal(path[0], problem.start) and np.array_equal(path[-1], problem.goal)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= MAX_STEP_RAD + 1e-12, f"largest step {steps.max():.4f} rad"
    residuals = np.array([np.linalg.norm(con.value(q, c)) for q in path])
    assert residuals.max() <= 1e-3, f"largest ||h|| {residuals.max():.2e}"
    assert np.all(path >= robot.lower_rad - 1e-9) and np.all(path <= robot.upper_rad + 1e-9)
    fresh = scenario.collision_checker(c, list(problem.scene.boxes))
    assert all(fresh.is_valid(q) for q in path)
    for q in path[::10]:
        assert fresh.colliding_pairs(q) == []  # exhaustive pair loop, no broad phase

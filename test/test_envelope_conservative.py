"""The sphere envelope + SDF is conservative with respect to Coal's exact mesh check."""

import numpy as np
import pytest
import torch

from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.world.geometry import Box
from lpo_planner.world.sdf import SignedDistanceField
from lpo_planner.world.voxelize import voxelize_boxes


def _random_boxes(scenario, rng, n=3):
    lo, hi = scenario.grid.origin_m, scenario.grid.max_corner_m
    centre = lo + (hi - lo) * rng.uniform(0.25, 0.75, 3)
    boxes = []
    for _ in range(n):
        centre = lo + (hi - lo) * rng.uniform(0.2, 0.8, 3)
        boxes.append(Box(center_m=centre, size_m=rng.uniform(0.05, 0.25, 3)))
    return boxes


@pytest.mark.parametrize("name", ["panda_orientation", "panda_dual", "ur5_orientation"])
def test_spheres_and_sdf_catch_coal_collisions(name):
    scenario = load_scenario(name)
    rng = np.random.default_rng(7)
    c = scenario.constraint.default_condition
    coal_hits = sphere_hits = both = 0
    for scene in range(5):
        boxes = _random_boxes(scenario, rng)
        checker = scenario.collision_checker(c, boxes)
        occupancy = voxelize_boxes(list(scenario.fixed_boxes) + boxes, scenario.grid)
        sdf = SignedDistanceField.from_occupancy(occupancy, scenario.grid)
        q = scenario.robot.random_configurations(rng, 200)
        centres, radii = scenario.envelope_torch(torch.tensor(q), np.tile(c, (len(q), 1)))
        d_min = sdf.envelope_min_distance(centres.numpy(), radii.numpy())
        for qi, d in zip(q, d_min):
            coal_hit = checker.in_collision_with_environment(qi)
            coal_hits += coal_hit
            sphere_hits += d < 0
            both += coal_hit and d < 0
    rate = both / coal_hits
    print(
        f"{name}: {coal_hits} Coal collisions in 1000 configurations, "
        f"{rate:.1%} also caught by spheres + SDF "
        f"(spheres flag {sphere_hits})"
    )
    assert coal_hits > 50
    assert rate >= 0.99

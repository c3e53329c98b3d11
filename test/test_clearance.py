"""lpo_planner.clearance: one configuration's envelope clearance and its gradient by Pinocchio,
against the batched torch formula the distance labels use."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lpo_planner.clearance import EnvelopeClearance
from lpo_planner.geometry import Box
from lpo_planner.grid import voxelize_boxes
from lpo_planner.problems import load_problem_set
from lpo_planner.scenarios import load_scenario
from lpo_planner.sdf import SignedDistanceField


def _torch_clearance(scenario, sdf, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    qt = torch.as_tensor(q, dtype=torch.float64).requires_grad_(True)
    centres, radii = scenario.envelope_torch(qt, c.reshape(len(q), -1))
    d = sdf.envelope_min_distance_torch(centres, radii)
    (g,) = torch.autograd.grad(d.sum(), qt)
    return d.detach().numpy(), g.numpy()


@pytest.mark.parametrize("name", ["panda_orientation", "panda_dual"])
def test_clearance_and_gradient_match_the_torch_labels(name):
    """Value and gradient agree with ``envelope_torch`` + ``envelope_min_distance_torch`` at the
    committed problems' starts, some of them touching a box placed on the robot, and the
    gradient agrees with central differences."""
    scenario = load_scenario(name)
    problems = load_problem_set(name)
    q = np.concatenate([problems.starts[:6], problems.goals[:6]])
    c = np.concatenate([problems.conditions[:6], problems.conditions[:6]]).reshape(12, -1)
    # a box around the sphere of the first start nearest the grid's centre: that
    # configuration's clearance is negative
    centres = EnvelopeClearance(scenario, c[0]).centres(q[0])
    middle = (scenario.grid.origin_m + scenario.grid.max_corner_m) / 2
    boxes = [Box(centres[np.argmin(np.linalg.norm(centres - middle, axis=1))], np.full(3, 0.12))]
    sdf = SignedDistanceField.from_occupancy(voxelize_boxes(boxes, scenario.grid), scenario.grid)
    want_d, want_g = _torch_clearance(scenario, sdf, q, c)
    assert want_d.min() < 0 and np.ptp(want_d) > 1e-2  # the box touches the robot; values differ
    for qi, ci, d, g in zip(q, c, want_d, want_g):
        got_d, got_g = EnvelopeClearance(scenario, ci)(qi, sdf)
        assert got_d == pytest.approx(d, abs=1e-9)
        assert np.allclose(got_g, g, atol=1e-6)
    i = int(np.argmax(np.abs(want_g).max(axis=1)))  # where the field has a slope
    clearance = EnvelopeClearance(scenario, c[i])
    eps = 1e-6
    _, g0 = clearance(q[i], sdf)
    assert np.abs(g0).max() > 1e-3
    for k in range(scenario.robot.nq):
        step = np.zeros(scenario.robot.nq)
        step[k] = eps
        fd = (clearance(q[i] + step, sdf)[0] - clearance(q[i] - step, sdf)[0]) / (2 * eps)
        assert fd == pytest.approx(g0[k], abs=1e-5)

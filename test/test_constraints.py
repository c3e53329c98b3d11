import numpy as np
import pytest

from lpo_planner.kinematics.constraints import (
    ClosedChainConstraint,
    ClosedChainLevelConstraint,
    OrientationConstraint,
    hand_to_hand_transform,
    project,
    tray_placement,
)

TOL = 1e-4


@pytest.fixture(scope="module")
def constraints(panda, dual_panda):
    return {
        "orientation": OrientationConstraint(panda),
        "closed_chain": ClosedChainConstraint(dual_panda),
        "closed_chain_level": ClosedChainLevelConstraint(dual_panda),
    }


def random_condition(con, rng):
    if con.condition_dim == 0:
        return con.default_condition
    return rng.uniform(con.condition_lower, con.condition_upper)


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
def test_jacobian_matches_central_differences(constraints, name):
    con = constraints[name]
    rng = np.random.default_rng(2)
    eps = 1e-6
    for q in con.robot.random_configurations(rng, 10):
        c = random_condition(con, rng)
        _, jac = con.value_and_jacobian(q, c)
        num = np.empty_like(jac)
        for i in range(len(q)):
            e = np.zeros(len(q))
            e[i] = eps
            num[:, i] = (con.value(q + e, c) - con.value(q - e, c)) / (2 * eps)
        assert np.abs(jac - num).max() < 1e-6


def _converged_ok(con, res, c):
    assert res.residual <= TOL
    assert con.robot.within_limits(res.q)
    assert np.linalg.norm(con.value(res.q, c)) <= TOL


@pytest.mark.parametrize(
    "name, minimum", [("orientation", 0.85), ("closed_chain", 0.85), ("closed_chain_level", 0.60)]
)
def test_projection_from_uniform_random(constraints, name, minimum):
    con = constraints[name]
    rng = np.random.default_rng(3)
    n = 150
    converged = 0
    for q in con.robot.random_configurations(rng, n):
        c = random_condition(con, rng)
        res = project(con, q, c, tolerance=TOL)
        if res.converged:
            converged += 1
            _converged_ok(con, res, c)
            if name == "orientation":  # the single-root chart lands on the intended side
                assert con.axis_alignment(res.q) > 1 - 1e-6
    rate = converged / n
    print(f"{name}: {rate:.1%} of uniform random starts converge")
    assert rate >= minimum


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
def test_projection_from_noisy_manifold_points(constraints, name):
    con = constraints[name]
    rng = np.random.default_rng(4)
    on_manifold = []
    while len(on_manifold) < 60:
        c = random_condition(con, rng)
        res = project(con, con.robot.random_configurations(rng, 1)[0], c)
        if res.converged:
            on_manifold.append((res.q, c))
    ok = 0
    for q, c in on_manifold:
        noisy = np.clip(q + rng.normal(0, 0.05, q.shape), con.robot.lower_rad, con.robot.upper_rad)
        res = project(con, noisy, c)
        if res.converged:
            ok += 1
            _converged_ok(con, res, c)
    assert ok / len(on_manifold) >= 0.99


def test_closed_chain_solution_holds_the_tray(constraints):
    con = constraints["closed_chain"]
    rng = np.random.default_rng(5)
    c = np.array([0.5, 0.05, 0.3])
    for q in con.robot.random_configurations(rng, 30):
        res = project(con, q, c)
        if res.converged:
            left, right = con.robot.ee_poses(res.q)
            rel = left.actInv(right)
            target = hand_to_hand_transform(c)
            assert np.allclose(rel.translation, target.translation, atol=1e-4)
            assert np.allclose(rel.rotation, target.rotation, atol=1e-4)
            return
    pytest.fail("no projection converged")


def test_level_tray_normal_points_up(constraints):
    con = constraints["closed_chain_level"]
    rng = np.random.default_rng(6)
    found = 0
    for q in con.robot.random_configurations(rng, 40):
        c = random_condition(con, rng)
        res = project(con, q, c)
        if res.converged:
            left = con.robot.ee_poses(res.q)[0]
            normal = (left * tray_placement(c)).rotation[:, 2]
            assert normal[2] > 1 - 1e-6
            found += 1
    assert found > 10


@pytest.mark.parametrize(
    "name, q, c, match",
    [
        ("orientation", np.zeros(6), None, "shape"),
        ("orientation", np.full(7, np.nan), None, "NaN"),
        ("orientation", np.zeros(7), [0.3], "condition must have 0"),
        ("closed_chain", np.zeros(14), [0.3, 0.05], "condition must have 3"),
        ("closed_chain", np.zeros(14), [0.9, 0.05, 0.2], r"condition\[0\]"),
        ("closed_chain", np.zeros(14), [0.3, 0.05, -0.1], r"condition\[2\]"),
        ("closed_chain_level", np.zeros(14), [0.3, np.nan, 0.2], "NaN"),
    ],
)
def test_bad_input_raises_value_error(constraints, name, q, c, match):
    con = constraints[name]
    with pytest.raises(ValueError, match=match):
        project(con, q, c)
    with pytest.raises(ValueError, match=match):
        con.residual(q, c)


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
def test_stacked_values_and_jacobians_match_the_per_row_ones(constraints, name):
    """The closed chains' vectorised h and dh/dq (batch_kinematics) equal Pinocchio's, row by row,
    at random configurations and conditions."""
    con = constraints[name]
    rng = np.random.default_rng(7)
    q = con.robot.random_configurations(rng, 64)
    c = np.array([random_condition(con, rng) for _ in q]).reshape(len(q), -1)
    h, jac = con.values_and_jacobians(q, c)
    assert h.shape == (64, con.dim) and jac.shape == (64, con.dim, con.robot.nq)
    for qi, ci, hi, ji in zip(q, c, h, jac):
        h_row, j_row = con.value_and_jacobian(qi, ci)
        np.testing.assert_allclose(hi, h_row, atol=1e-10)
        np.testing.assert_allclose(ji, j_row, atol=1e-9)


def test_batch_kinematics_and_se3_log_match_pinocchio(dual_panda):
    """Joint and frame placements, LOCAL Jacobians, log6 and Jlog6 on stacks against Pinocchio's
    own."""
    import pinocchio as pin

    from lpo_planner.kinematics.batched import BatchKinematics, jlog6, log6

    model, data = dual_panda.model, dual_panda.model.createData()
    q = dual_panda.random_configurations(np.random.default_rng(3), 32)
    kin = BatchKinematics(model, dual_panda.ee_frame_ids)
    rot, pos, jac = kin.frames(q)
    joint_rot, joint_pos = kin.joints(q)
    for k, qk in enumerate(q):
        pin.computeJointJacobians(model, data, qk)
        for j in range(model.njoints):
            np.testing.assert_allclose(joint_rot[j, k], data.oMi[j].rotation, atol=1e-12)
            np.testing.assert_allclose(joint_pos[j, k], data.oMi[j].translation, atol=1e-12)
        for f, fid in enumerate(dual_panda.ee_frame_ids):
            pose = pin.updateFramePlacement(model, data, fid)
            np.testing.assert_allclose(rot[k, f], pose.rotation, atol=1e-12)
            np.testing.assert_allclose(pos[k, f], pose.translation, atol=1e-12)
            np.testing.assert_allclose(
                jac[k, f],
                pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL),
                atol=1e-12,
            )
    # relative hand poses: generic rotations, plus one near identity and one at pi
    r_rel = np.concatenate(
        [
            rot[:, 0].transpose(0, 2, 1) @ rot[:, 1],
            [pin.exp3(np.array([1e-7, 0, 0]))],
            [pin.exp3(np.array([0, np.pi, 0]))],
        ]
    )
    p_rel = np.concatenate([pos[:, 1] - pos[:, 0], [[0.1, 0.2, 0.3]], [[0.3, -0.1, 0.2]]])
    logs, jlogs = log6(r_rel, p_rel), jlog6(r_rel, p_rel)
    for r, p, lg, jl in zip(r_rel, p_rel, logs, jlogs):
        np.testing.assert_allclose(lg, pin.log6(pin.SE3(r, p)).vector, atol=1e-9)
        np.testing.assert_allclose(jl, pin.Jlog6(pin.SE3(r, p)), atol=1e-6)


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
@pytest.mark.parametrize("stacked_from", [0, 10**6])
def test_newton_iterates_equal_projects_first_steps(constraints, name, stacked_from, monkeypatch):
    """All rows stepping together (or row by row, the small-batch path) give project's iterates
    after k steps (max_iterations=k), also where a row converges early (a manifold point) or
    starts outside the limits."""
    from lpo_planner.kinematics import constraints as module
    from lpo_planner.kinematics.constraints import newton_iterates

    monkeypatch.setattr(module, "STACKED_NEWTON_MIN_ROWS", stacked_from)

    con = constraints[name]
    rng = np.random.default_rng(11)
    q = con.robot.random_configurations(rng, 40)
    c = np.array([random_condition(con, rng) for _ in q]).reshape(len(q), -1)
    q[0] = project(con, q[0], c[0]).q  # already on the manifold: no step
    q[1] = con.robot.upper_rad + 0.3  # clipped first, as project does
    for k in (1, 3):
        batch = newton_iterates(con, q, c, k)
        rows = np.array(
            [project(con, qi, ci, max_iterations=k, validate=False).q for qi, ci in zip(q, c)]
        )
        np.testing.assert_allclose(batch, rows, atol=1e-8)
    np.testing.assert_allclose(newton_iterates(con, q[:1], c[0], 2), q[:1], atol=1e-12)


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
@pytest.mark.parametrize("serial_below", [1, 8, 10**6])
def test_project_rows_equal_project_row_by_row(constraints, name, serial_below):
    """Stacked projections (all rows, rows until few are left, or none) give project's
    convergence, step counts and configurations, also for a row that starts on the manifold,
    one outside the limits and one that cannot converge in the steps allowed."""
    from lpo_planner.kinematics.constraints import project_rows

    con = constraints[name]
    rng = np.random.default_rng(5)
    q = con.robot.random_configurations(rng, 48)
    c = np.array([random_condition(con, rng) for _ in q]).reshape(len(q), -1)
    first = next(
        i
        for i, (qi, ci) in enumerate(zip(q, c))
        if project(con, qi, ci, max_iterations=500).converged
    )
    q[0], c[0] = project(con, q[first], c[first], max_iterations=500).q, c[first]
    q[1] = con.robot.upper_rad + 0.3
    for max_iterations in (3, 60):
        got = project_rows(
            con, q, c, tolerance=1e-4, max_iterations=max_iterations, serial_below=serial_below
        )
        rows = [
            project(con, qi, ci, tolerance=1e-4, max_iterations=max_iterations, validate=False)
            for qi, ci in zip(q, c)
        ]
        np.testing.assert_array_equal(got.converged, [r.converged for r in rows])
        np.testing.assert_array_equal(got.iterations, [r.iterations for r in rows])
        np.testing.assert_allclose(got.q, [r.q for r in rows], atol=1e-7)
        assert got.converged[0] and got.iterations[0] == 0
        assert np.all((got.q >= con.robot.lower_rad) & (got.q <= con.robot.upper_rad))
        assert (
            0 < got.converged.sum() < len(q)
            if max_iterations == 3
            else got.converged.sum() > len(q) // 2
        )


def _reference_projection(con, q, c, steps, tolerance=1e-4):
    """Paper eq. (1) written out plainly: q <- clip(q - J^+ h), the largest joint change capped at
    pi, until ||h|| <= tolerance or ``steps`` steps; returns (q, converged, steps taken)."""
    q = np.clip(q, con.robot.lower_rad, con.robot.upper_rad)
    for it in range(steps + 1):
        h, jac = con.value_and_jacobian(q, c)
        if np.linalg.norm(h) <= tolerance:
            return q, True, it
        if it == steps:
            return q, False, steps
        dq = np.linalg.pinv(jac) @ h
        dq *= min(1.0, np.pi / np.abs(dq).max())
        q = np.clip(q - dq, con.robot.lower_rad, con.robot.upper_rad)


@pytest.mark.parametrize("name", ["orientation", "closed_chain", "closed_chain_level"])
def test_the_one_newton_loop_agrees_with_a_plain_reference(constraints, name):
    """project, project_rows (stacked and row by row) and newton_iterates, all one loop
    (``_newton_loop`` / ``_newton_rows``), give the plain eq. (1) iteration's result."""
    from lpo_planner.kinematics.constraints import newton_iterates, project_rows

    con = constraints[name]
    rng = np.random.default_rng(21)
    q = con.robot.random_configurations(rng, 12)
    c = np.array([random_condition(con, rng) for _ in q]).reshape(len(q), -1)
    for steps in (2, 40):
        ref = [_reference_projection(con, qi, ci, steps) for qi, ci in zip(q, c)]
        ref_q = np.array([r[0] for r in ref])
        for serial_below in (1, 10**6):
            rows = project_rows(con, q, c, max_iterations=steps, serial_below=serial_below)
            np.testing.assert_array_equal(rows.converged, [r[1] for r in ref])
            np.testing.assert_array_equal(rows.iterations, [r[2] for r in ref])
            np.testing.assert_allclose(rows.q, ref_q, atol=1e-7)
        single = [
            project(con, qi, ci, max_iterations=steps, validate=False) for qi, ci in zip(q, c)
        ]
        np.testing.assert_allclose([r.q for r in single], ref_q, atol=1e-7)
        np.testing.assert_array_equal([r.iterations for r in single], [r[2] for r in ref])
        if steps == 2:
            np.testing.assert_allclose(newton_iterates(con, q, c, steps), ref_q, atol=1e-7)


def test_skew_is_the_cross_product_matrix():
    """``batch_kinematics.skew``, the one [v]x, for one vector and a stack: [v]x w = v x w."""
    from lpo_planner.kinematics.batched import skew

    rng = np.random.default_rng(22)
    v, w = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(v), w), np.cross(v, w), atol=1e-14)
    np.testing.assert_allclose(skew(v[0]) @ w[0], np.cross(v[0], w[0]), atol=1e-14)
    assert skew(v[0]).shape == (3, 3)


def test_the_flipped_axis_is_refused_without_a_warning():
    """The chart's pole (the held axis exactly upside down, as a joint at a round value gives):
    a non-finite value, which no projection or check accepts, and no RuntimeWarning on the
    planner's stderr."""
    import warnings

    from lpo_planner.kinematics.constraints import _axis_rows, _basis_with_last

    up = np.array([0.0, 0.0, 1.0])
    flipped = np.diag([1.0, -1.0, -1.0])
    skew = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        h, jac = _axis_rows(flipped, np.ones((6, 7)), up, skew, _basis_with_last(up))
    assert jac.shape == (2, 7)
    assert not np.all(np.isfinite(h))

"""The benchmark headline: targets met or missed from the runs as measured."""

from lpo_planner.bench.headline import headline_table, headlines
from lpo_planner.bench.planners import RunRecord


def _run(scenario, tier, planner, problem, time_s, solved=True, fallback=0):
    return RunRecord(
        scenario,
        problem,
        planner,
        0,
        "solved" if solved else "timed_out",
        planning_time_s=time_s,
        tier=tier,
        fallback=fallback,
    )


def test_ratios_on_common_successes_and_targets_missed():
    runs = [
        _run("panda_dual", "hard", "lcbirrt_lpo_i5", 0, 1.0),
        _run("panda_dual", "hard", "lcbirrt_lpo_i5", 1, 3.0, fallback=1),
        _run("panda_dual", "hard", "cbirrt2", 0, 4.0),
        _run("panda_dual", "hard", "cbirrt2", 1, 20.0, solved=False),
        _run("panda_dual", "hard", "lcbirrt", 0, 1.0),
        _run("panda_dual", "hard", "lcbirrt", 1, 3.0),
    ]
    (h,) = headlines(runs)
    assert (h.solved, h.runs, h.fallback_solved) == (2, 2, 1)
    ratios = {ref: (ratio, n, bound) for ref, ratio, n, bound in h.ratios}
    assert ratios["cbirrt2"] == (0.25, 1, 0.33)  # only problem 0 is common; hard-tier bound
    assert ratios["lcbirrt"][:2] == (1.0, 2)
    assert "ompl_rrtconnect" not in ratios  # absent row: no verdict
    missed = h.missed()
    assert missed == ["/lcbirrt 1.00 > 0.85", "fallback 50% > 5%"]
    table = headline_table(runs)
    assert "| panda_dual | hard | 2/2 | 2.00 | 0.25 (1) (<= 0.33) |" in table


def test_a_failed_run_and_the_single_arm_bounds():
    runs = [
        _run("panda_orientation", "standard", "lcbirrt_lpo_i5", 0, 0.4),
        _run("panda_orientation", "standard", "lcbirrt_lpo_i5", 1, 20.0, solved=False),
        _run("panda_orientation", "standard", "cbirrt2", 0, 1.0),
        _run("panda_orientation", "standard", "lcbirrt", 0, 0.1),
        _run("panda_orientation", "standard", "ompl_rrtconnect", 0, 1.0),
    ]
    (h,) = headlines(runs)
    ratios = {ref: (ratio, n, bound) for ref, ratio, n, bound in h.ratios}
    assert ratios["cbirrt2"][2] == 0.5
    assert "lcbirrt" not in ratios  # LPO's own contribution is a dual-arm target only
    assert h.missed() == ["solved 1/2", "/ompl_rrtconnect 0.40 > 0.33"]

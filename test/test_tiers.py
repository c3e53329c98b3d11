"""The benchmark tiers and the time split: the hard and foreign generators draw valid problems
of the scenes they promise, ``lpo-planner bench --tier`` plans a tier's committed problems, and
a plan's profile accounts for its search time.

Run time here: about 40 s.
"""

import csv
import json

import numpy as np
import pytest

from lpo_planner.bench.planners import CSV_COLUMNS, PROFILE_COLUMNS, read_runs
from lpo_planner.bench.report import split_table
from lpo_planner.cli import main
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.scenarios.problems import load_problem
from lpo_planner.scenarios.tiers import (
    TIER_SEED_BASE,
    check_tier,
    make_tier_problem,
    tier_scenario,
)
from lpo_planner.world.voxelize import voxelize_boxes


def _valid_endpoints(scenario, problem):
    checker = scenario.collision_checker(problem.condition, problem.scene.boxes)
    for q in (problem.start, problem.goal):
        assert scenario.robot.within_limits(q)
        assert scenario.constraint.residual(q, problem.condition) <= 1e-3
        assert checker.is_valid(q)


@pytest.mark.parametrize("name", ["panda_orientation", "panda_dual"])
def test_a_foreign_scene_has_no_fixtures_and_sensor_like_clutter(name):
    base = load_scenario(name)
    scenario = tier_scenario(base, "foreign")
    assert scenario.fixed_boxes == () and base.fixed_boxes != ()
    p = make_tier_problem(base, "foreign", TIER_SEED_BASE["foreign"] + 3)
    _valid_endpoints(scenario, p)
    cells = [b for b in p.scene.boxes if np.allclose(b.size_m, scenario.grid.resolution_m)]
    others = [b for b in p.scene.boxes if b not in cells]
    assert 20 <= len(cells) <= 60 and len(others) <= 6
    assert all(0.03 - 1e-9 <= e <= 0.30 + 1e-9 for b in others for e in b.size_m)
    # the occupancy the networks see holds the scene's boxes and not the absent fixtures
    assert np.array_equal(p.scene.occupancy, voxelize_boxes(list(p.scene.boxes), scenario.grid))


def test_a_hard_single_arm_scene_is_a_two_compartment_shelf_with_windows():
    base = load_scenario("panda_orientation")
    p = make_tier_problem(base, "hard", TIER_SEED_BASE["hard"] + 1)
    _valid_endpoints(base, p)
    upper = [s for s in base.spec.hard.structure if hasattr(s, "center_m")]  # the upper board
    assert len(upper) == 3
    for u in upper:
        assert any(
            np.allclose(b.center_m, u.center_m) and np.allclose(b.size_m, u.size_m)
            for b in p.scene.boxes
        )
    panels = [b for b in p.scene.boxes if abs(b.center_m[0] - 0.44) < 1e-9]
    assert len(panels) >= 4  # each front panel: the pieces around its window
    # the cup starts under the fixture's board and ends between the two boards
    tcp = [
        base.robot.frame_pose(q, base.robot.ee_frames[0]).translation for q in (p.start, p.goal)
    ]
    assert tcp[0][2] < 0.43 < 0.47 < tcp[1][2] < 0.83
    assert p.direct_path_collides


def test_a_hard_dual_arm_scene_has_the_tray_start_and_end_under_boards():
    from lpo_planner.scenarios.scenes import held_point

    base = load_scenario("panda_dual")
    p = make_tier_problem(base, "hard", TIER_SEED_BASE["hard"] + 1)
    _valid_endpoints(base, p)
    boards = [b for b in p.scene.boxes if np.allclose(b.size_m, (0.34, 0.9, 0.04))]
    assert len(boards) == 2
    for q in (p.start, p.goal):
        tray = held_point(base, q, p.condition)
        over = [b for b in boards if abs(tray[1] - b.center_m[1]) <= 0.45]
        assert len(over) == 1 and tray[2] < over[0].center_m[2]
        assert abs(tray[0] - over[0].center_m[0]) <= 0.17 + 0.05  # under it, or at its edge


def test_tier_names_are_checked():
    assert check_tier("hard") == "hard"
    with pytest.raises(ValueError, match="unknown tier 'easy'; known: standard, hard, foreign"):
        check_tier("easy")
    with pytest.raises(ValueError, match="standard problems come from"):
        make_tier_problem(load_scenario("panda_orientation"), "standard", 1)


def test_a_plan_profile_accounts_for_the_search():
    s = load_scenario("panda_orientation")
    p = load_problem(s, 1)
    for name in ("cbirrt2", "lcbirrt_lpo"):
        r = planner_for_problem(name, s, p).plan(
            p.start, p.goal, p.condition, time_limit_s=20.0, seed=0
        )
        assert r.success, r.message
        prof = r.profile
        assert prof.collision_checks > 0 and prof.projections > 0
        split = prof.network_time_s + prof.projection_time_s + prof.collision_time_s
        assert 0 < split <= r.search_time_s + prof.lazy_check_time_s + 1e-6
        if name == "cbirrt2":
            assert prof.network_queries == 0 and prof.latent_edges == prof.q_edges == 0
        else:
            assert prof.network_queries > 0 and prof.network_time_s > 0
            assert prof.latent_edges + prof.q_edges >= 1


def test_bench_plans_a_tier_and_reports_its_time_split(tmp_path, monkeypatch):
    """A tier's problems are those of its committed set; here a one-problem foreign set."""
    from lpo_planner.scenarios import problems
    from lpo_planner.scenarios.problems import problem_set_of, save_problem_set

    base = load_scenario("panda_orientation")
    p = make_tier_problem(base, "foreign", TIER_SEED_BASE["foreign"])
    monkeypatch.setattr(problems, "PROBLEM_SET_DIR", tmp_path)
    save_problem_set(
        problem_set_of(base.name, [p], np.array([-1])), tmp_path / "panda_orientation_foreign.npz"
    )
    out = tmp_path / "bench"
    argv = ["bench", "--scenario", "panda_orientation", "--tier", "foreign", "--planner"]
    assert (
        main(
            [
                *argv,
                "cbirrt2",
                "lcbirrt_lpo_i5",
                "--time-limit",
                "20",
                "--out",
                str(out),
                "--no-progress",
                "--problems",
                "1",
            ]
        )
        == 0
    )
    runs = read_runs(out / "runs.csv")
    assert {r.tier for r in runs} == {"foreign"} and all(r.success for r in runs)
    table = (out / "panda_orientation_foreign.md").read_text()
    assert "Time split and counts" in table
    split = split_table(runs)
    lpo = next(line for line in split.splitlines() if line.startswith("| lcbirrt_lpo_i5 |"))
    assert lpo.count("%") >= 4 and "0/1" in lpo  # shares of the split; no fallback solution


def test_a_runs_file_from_before_the_profile_columns_still_reads(tmp_path):
    old = CSV_COLUMNS[: -len(PROFILE_COLUMNS)]
    path = tmp_path / "runs.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old)
        w.writeheader()
        w.writerow(
            {k: 0 for k in old}
            | {"scenario": "s", "planner": "cbirrt2", "status": "solved", "message": ""}
        )
    (run,) = read_runs(path)
    assert run.tier == "standard" and run.collision_checks == 0


def test_the_bench_runs_by_default_the_scenarios_that_have_the_tier():
    from lpo_planner.cli import bench_scenarios
    from lpo_planner.scenarios.problems import problem_set_path

    hard = bench_scenarios(["hard"])
    assert {"panda_orientation", "panda_dual", "panda_dual_orientation"} <= set(hard)
    assert "ur5_orientation" in bench_scenarios(["standard"])
    assert "ur5_orientation" not in bench_scenarios(["standard", "hard"])
    assert all(problem_set_path(s, "hard").exists() for s in hard)


def test_an_unknown_tier_is_refused_by_the_bench_command():
    with pytest.raises(SystemExit):
        main(["bench", "--tier", "easy", "--problems", "1"])


COMMITTED = [
    (s, t)
    for s in ("panda_orientation", "panda_dual", "panda_dual_orientation")
    for t in ("hard", "foreign")
]


@pytest.mark.parametrize(("name", "tier"), COMMITTED)
def test_a_committed_tier_holds_valid_screened_problems(name, tier):
    """Every committed problem of a tier: endpoints within the limits, on the manifold and free
    in its scene under Coal; it is the next accepted candidate of the screening record, whose
    runs show it solvable within 120 s (and, on the hard tier, unsolved by CBiRRT2 in 5 s)."""
    from lpo_planner.bench.tier_generation import HARD_SCREEN_S, SCREEN_SEED, load_evidence
    from lpo_planner.scenarios.problems import load_problem_set

    scenario = tier_scenario(load_scenario(name), tier)
    ps = load_problem_set(name, tier=tier)
    record = load_evidence(name, tier)
    accepted = [c for c in record["candidates"] if c["accepted"]]
    assert [c["seed"] for c in accepted] == [int(x) for x in ps.seeds]
    assert all(s >= TIER_SEED_BASE[tier] for s in ps.seeds)
    for k, cand in enumerate(accepted):
        runs = cand["runs"]
        # solved by a run whose search had 60 s, the whole answer within 120 s
        assert runs[-1]["status"] == "solved" and runs[-1]["planning_time_s"] <= 120.0
        assert all(r["status"] == "timed_out" for r in runs[:-1])
        if tier == "hard":
            assert runs[0] == {
                "planner": "cbirrt2",
                "seed": SCREEN_SEED,
                "status": "timed_out",
                "planning_time_s": pytest.approx(HARD_SCREEN_S, abs=0.5),
            }
        _valid_endpoints(scenario, load_problem(scenario, k, ps))


@pytest.mark.parametrize("name", ["panda_orientation", "panda_dual", "panda_dual_orientation"])
def test_the_quickest_foreign_problem_solves_again_as_recorded(name):
    from lpo_planner.bench.tier_generation import load_evidence
    from lpo_planner.scenarios.problems import load_problem_set

    scenario = tier_scenario(load_scenario(name), "foreign")
    ps = load_problem_set(name, tier="foreign")
    accepted = [c for c in load_evidence(name, "foreign")["candidates"] if c["accepted"]]
    k = int(np.argmin([c["runs"][-1]["planning_time_s"] for c in accepted]))
    run = accepted[k]["runs"][-1]
    p = load_problem(scenario, k, ps)
    r = planner_for_problem(run["planner"], scenario, p).plan(
        p.start, p.goal, p.condition, time_limit_s=60.0, seed=run["seed"]
    )
    assert r.success, r.message


def test_bench_report_merges_runs_of_one_limit_and_refuses_mixed_limits(tmp_path):
    for name, limit in (("a", 2), ("b", 2), ("c", 3)):
        out = tmp_path / name
        assert (
            main(
                [
                    "bench",
                    "--scenario",
                    "panda_orientation",
                    "--planner",
                    "cbirrt2",
                    "--problems",
                    "1",
                    "--time-limit",
                    str(limit),
                    "--out",
                    str(out),
                    "--no-progress",
                ]
            )
            == 0
        )
    merged = tmp_path / "merged"
    runs = [str(tmp_path / n / "runs.csv") for n in "ab"]
    assert main(["bench-report", *runs, "--out", str(merged)]) == 0
    table = (merged / "panda_orientation.md").read_text()
    assert "| cbirrt2 | 2 |" in table  # the two runs in one row
    from lpo_planner.bench.planners import read_runs

    assert len(read_runs(merged / "runs.csv")) == 2  # the merged runs, readable again
    assert (merged / "headline.md").is_file()
    # the machine line is the one the bench runs recorded (one torch thread), not the
    # reporting process's
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert main(["bench-report", *runs, "--out", str(merged)]) == 0
    finally:
        torch.set_num_threads(threads)
    assert "(1 threads)" in (merged / "headline.md").read_text()
    mixed = [*runs, str(tmp_path / "c" / "runs.csv")]
    assert main(["bench-report", *mixed, "--out", str(merged)]) == 2


def test_tier_generation_resumes_from_its_record(tmp_path, monkeypatch):
    """Generation continues after the last recorded candidate, and a kept problem the record
    does not list (a stop between the two writes) is dropped and screened again."""
    from lpo_planner.bench import tier_generation as tg
    from lpo_planner.scenarios.problems import load_problem_set

    def screen(scenario, tier, problem, models_root=None):
        seed = int(problem.scene.seed)
        return tg.Candidate(seed, seed % 2 == 0, "even seed", [])

    monkeypatch.setattr(tg, "screen", screen)
    paths = {"set_path": tmp_path / "s.npz", "record_path": tmp_path / "s.json"}
    assert tg.generate_tier("panda_orientation", "foreign", 2, log=lambda _: None, **paths) == 2
    seeds = [int(s) for s in load_problem_set("panda_orientation", paths["set_path"]).seeds]
    base = TIER_SEED_BASE["foreign"]
    assert seeds == [base, base + 2]
    record = tg.load_evidence("panda_orientation", "foreign", paths["record_path"])
    record["candidates"] = record["candidates"][:-1]  # the last kept one is not recorded
    paths["record_path"].write_text(json.dumps(record))
    assert tg.generate_tier("panda_orientation", "foreign", 3, log=lambda _: None, **paths) == 3
    seeds = [int(s) for s in load_problem_set("panda_orientation", paths["set_path"]).seeds]
    assert seeds == [base, base + 2, base + 4]
    done = tg.load_evidence("panda_orientation", "foreign", paths["record_path"])["candidates"]
    assert [c["seed"] for c in done] == list(range(base, base + 5))

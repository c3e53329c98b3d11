"""Data generation (lpo_planner.training.generate): small runs of every scenario, checked against
independent recomputations (constraint value, joint limits, Coal self collision, voxelisation,
SDF, envelope distance), plus determinism, resume and argument errors."""

import json

import numpy as np
import pytest

from lpo_planner import cli
from lpo_planner.scenarios.definitions import SCENARIO_NAMES, load_scenario
from lpo_planner.scenarios.problems import (
    PORTABLE_REGENERATION,
    REGENERATION_ATOL_RAD,
    load_problem_set,
)
from lpo_planner.scenarios.scenes import build_scene
from lpo_planner.training import generate as gen
from lpo_planner.training.generate import GenerateConfig, generate, load_manifold, load_scene_file
from lpo_planner.world.collision import CollisionChecker
from lpo_planner.world.voxelize import box_index_range

SMALL = dict(size=30, scenes=2, test_scenes=1, workers=2, labels_per_class=10, progress=False)
SCENE_NAMES = ("train_0000", "train_0001", "test_0000")


def _small(name, out, **overrides):
    return generate(GenerateConfig(scenario=name, out_dir=out, **(SMALL | overrides)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One small run per scenario: {name: (scenario, folder, result)}."""
    out = tmp_path_factory.mktemp("data")
    return {name: (load_scenario(name), out / name, _small(name, out)) for name in SCENARIO_NAMES}


def _arrays(folder):
    """Every array of every file of a run (timings left out), by file and key."""
    files = [folder / "manifold.npz"] + [folder / "scenes" / f"{n}.npz" for n in SCENE_NAMES]
    out = {}
    for path in files:
        with np.load(path) as f:
            out |= {(path.name, k): f[k] for k in f.files if k != "generation_time_s"}
    return out


def _self_free(scenario, q, c) -> bool:
    return not CollisionChecker(scenario.robot, scenario.attached_objects(c)).in_self_collision(q)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_manifold_set(runs, name):
    scenario, folder, result = runs[name]
    assert result.manifold_written and result.success and result.scenes_written == 3
    q, c = load_manifold(folder / "manifold.npz")
    assert q.dtype == np.float64
    assert q.shape == (30, scenario.robot.nq) and c.shape == (30, scenario.condition_dim)
    for qi, ci in zip(q, c):
        assert np.linalg.norm(scenario.constraint.value(qi, ci)) <= 1e-4
        assert scenario.robot.within_limits(qi, tol_rad=0.0)
        assert _self_free(scenario, qi, ci)
    if scenario.condition_dim:  # 10 samples per condition, each condition within its bounds
        assert len(np.unique(c, axis=0)) == 3
        assert np.all(c == np.repeat(c[::10], 10, axis=0))
        assert np.all(
            (c >= scenario.constraint.condition_lower) & (c <= scenario.constraint.condition_upper)
        )
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["tolerance"] == 1e-4 and meta["size"] == 30 and meta["manifold"]["size"] == 30
    assert meta["code_version"] != "unknown"


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_scene_files(runs, name):
    scenario, folder, _ = runs[name]
    grid = scenario.grid
    for scene_name in SCENE_NAMES:
        rec = load_scene_file(folder / "scenes" / f"{scene_name}.npz")
        kind, index = scene_name.split("_")
        seed_of = gen.test_scene_seed if kind == "test" else gen.train_scene_seed
        assert rec.seed == seed_of(int(index), 0) and rec.scenario == name and rec.kind == kind
        # every box that reaches into the grid shows up in the occupancy
        for box in tuple(scenario.fixed_boxes) + rec.boxes:
            if np.any(box.max_corner_m < grid.origin_m) or np.any(
                box.min_corner_m > grid.max_corner_m
            ):
                continue
            lo, hi = box_index_range(box, grid)
            assert rec.occupancy[lo[0] : hi[0] + 1, lo[1] : hi[1] + 1, lo[2] : hi[2] + 1].any()
        # occupancy and SDF are those of the stored boxes; the SDF is negative exactly inside
        scene = build_scene(scenario, rec.seed, rec.boxes)
        assert np.array_equal(rec.occupancy, scene.occupancy)
        assert rec.sdf_m.dtype == np.float32
        assert np.array_equal(rec.sdf_m < 0, rec.occupancy)
        np.testing.assert_allclose(rec.sdf_m, scene.sdf.values_m, atol=1e-6)
        # distance labels: 10 colliding then 10 free, equal to a recomputation, on the manifold
        assert rec.label_q.shape == (20, scenario.robot.nq) and rec.label_c.shape == (
            20,
            scenario.condition_dim,
        )
        assert np.all(rec.label_d[:10] < 0) and np.all(rec.label_d[10:] >= 0)
        d = gen.envelope_min_distance(scenario, scene.sdf, rec.label_q, rec.label_c)
        np.testing.assert_allclose(rec.label_d, d, rtol=0, atol=1e-12)
        for qi, ci in zip(rec.label_q, rec.label_c):
            assert np.linalg.norm(scenario.constraint.value(qi, ci)) <= 1e-4
            assert scenario.robot.within_limits(qi, tol_rad=0.0) and _self_free(scenario, qi, ci)
        if scenario.condition_dim:
            assert len(np.unique(rec.label_c, axis=0)) == 20  # a random c per sample
        if kind == "test":  # with --seed 0 the test scenes are the committed benchmark problems
            ps = load_problem_set(name)
            k = int(index)
            assert ps.seeds[k] == rec.seed
            np.testing.assert_allclose(rec.condition, ps.conditions[k], rtol=0, atol=1e-12)
            if name in PORTABLE_REGENERATION:  # elsewhere another CPU may draw other endpoints
                np.testing.assert_allclose(
                    rec.start, ps.starts[k], rtol=0, atol=REGENERATION_ATOL_RAD
                )
                np.testing.assert_allclose(
                    rec.goal, ps.goals[k], rtol=0, atol=REGENERATION_ATOL_RAD
                )
            for q in (rec.start, rec.goal):  # a valid problem of that scene either way
                assert np.linalg.norm(scenario.constraint.value(q, rec.condition)) <= 1e-4
                assert scenario.robot.within_limits(q, tol_rad=0.0)
                assert scenario.collision_checker(rec.condition, rec.boxes).is_valid(q)
        else:
            assert rec.start is None


def test_independent_of_workers_and_resumes_an_extension(runs, tmp_path):
    """Fewer scenes with one worker, then extended: the same arrays as the two-worker run."""
    name = "panda_dual"
    first = _small(name, tmp_path, workers=1, scenes=1)
    assert first.scenes_written == 2
    second = _small(name, tmp_path, workers=1)
    assert (
        not second.manifold_written and second.scenes_written == 1 and second.scenes_skipped == 2
    )
    a, b = _arrays(runs[name][1]), _arrays(tmp_path / name)
    assert a.keys() == b.keys()
    for key in a:  # floats within rounding: each run's scenes come from other worker processes
        if np.issubdtype(a[key].dtype, np.floating):
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-9, err_msg=str(key))
        else:
            assert np.array_equal(a[key], b[key]), key


def test_other_seed_gives_other_data(runs, tmp_path):
    name = "panda_orientation"
    _small(name, tmp_path, seed=1, scenes=1, test_scenes=1)
    q0, _ = load_manifold(runs[name][1] / "manifold.npz")
    q1, _ = load_manifold(tmp_path / name / "manifold.npz")
    assert not np.allclose(q0, q1)
    r0 = load_scene_file(runs[name][1] / "scenes" / "train_0000.npz")
    r1 = load_scene_file(tmp_path / name / "scenes" / "train_0000.npz")
    assert r1.seed == gen.train_scene_seed(0, 1) == 1_000_000
    assert not np.array_equal(r0.sdf_m, r1.sdf_m) and not np.allclose(r0.label_q, r1.label_q)
    assert load_scene_file(tmp_path / name / "scenes" / "test_0000.npz").seed == 1_500_000


def _snapshot(folder):
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.rglob("*.npz"))}


def test_rerun_skips_and_keeps_files(runs):
    name = "panda_dual_orientation"
    folder = runs[name][1]
    before = _snapshot(folder)
    stale = folder / "scenes" / ".train_0000.npz.12345.tmp"  # what a killed run leaves
    stale.write_bytes(b"partial")
    again = _small(name, folder.parent)
    assert not again.manifold_written and again.scenes_written == 0 and again.scenes_skipped == 3
    assert again.timings_s["total"] < 5.0  # no worker was started
    assert _snapshot(folder) == before
    assert not stale.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scenario", "panda_triple"], "unknown scenario"),
        (["--scenario", "panda_dual", "--size", "0"], "size must be >= 1"),
        (["--scenario", "panda_dual", "--scenes", "-3"], "scenes must be >= 1"),
        (["--scenario", "panda_dual", "--test-scenes", "0"], "test_scenes must be >= 1"),
        (["--scenario", "panda_dual", "--workers", "0"], "workers must be >= 1"),
        (["--scenario", "panda_dual", "--seed", "-1"], "seed must be >= 0"),
    ],
)
def test_bad_arguments_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert cli.main(["generate", "--out", str(out), "--no-progress", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lpo-planner: error:") and message in err
    assert not out.exists()


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("not a folder")
    assert (
        cli.main(["generate", "--scenario", "panda_dual", "--out", str(out), "--no-progress"]) == 2
    )
    assert "is not a folder" in capsys.readouterr().err
    assert out.read_text() == "not a folder"


def test_files_from_other_settings_are_refused(runs):
    name = "panda_orientation"
    folder = runs[name][1]
    before = _snapshot(folder)
    meta = (folder / "metadata.json").read_bytes()
    with pytest.raises(ValueError, match="exists but its size is 30"):
        _small(name, folder.parent, size=40)
    with pytest.raises(ValueError, match="exists but its labels_per_class is 10"):
        _small(name, folder.parent, labels_per_class=11)
    assert _snapshot(folder) == before and (folder / "metadata.json").read_bytes() == meta


@pytest.mark.parametrize("name", ["panda_orientation", "panda_dual_orientation"])
def test_label_look_ahead_gives_the_labels_of_one_batch_at_a_time(name, monkeypatch):
    """Projecting several label batches in one stacked call and dropping what is left over gives
    the labels, counts and order of projecting one batch at a time."""
    from lpo_planner.scenarios.scenes import make_problem

    scenario = load_scenario(name)
    sdf = make_problem(scenario, gen.train_scene_seed(0)).scene.sdf
    got = {}
    for ahead in (1, 3):
        monkeypatch.setattr(gen, "LABEL_BATCHES_AHEAD", ahead)
        got[ahead] = gen.sample_distance_labels(
            scenario, sdf, np.random.default_rng(3), per_class=30
        )
    one, many = got.values()
    assert (one.n_colliding, one.n_free) == (many.n_colliding, many.n_free) == (30, 30)
    assert (one.attempts, one.converged, one.self_colliding) == (
        many.attempts,
        many.converged,
        many.self_colliding,
    )
    assert one.attempts > gen.LABEL_BATCH * 3  # more than one look-ahead call
    np.testing.assert_allclose(many.q, one.q, atol=1e-6)
    np.testing.assert_allclose(many.d, one.d, atol=1e-6)
    np.testing.assert_array_equal(many.c, one.c)


def test_ray_tasks_give_the_same_data_and_resume(runs, tmp_path):
    """A local 2-CPU Ray instance: one training scene, then extended to the full small run; the
    arrays match the worker-process run's (floats within rounding)."""
    name = "panda_dual"
    first = _small(name, tmp_path, scenes=1, ray=True)
    assert first.manifold_written and first.scenes_written == 2
    second = _small(name, tmp_path, ray=True)
    assert second.scenes_written == 1 and second.scenes_skipped == 2
    a, b = _arrays(runs[name][1]), _arrays(tmp_path / name)
    assert a.keys() == b.keys()
    for key in a:
        if np.issubdtype(a[key].dtype, np.floating):
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-9, err_msg=str(key))
        else:
            assert np.array_equal(a[key], b[key]), key


def test_ray_address_without_a_cluster_is_a_clear_error(tmp_path, capsys):
    args = ["generate", "--scenario", "panda_orientation", "--out", str(tmp_path)]
    code = cli.main([*args, "--size", "10", "--scenes", "1", "--ray", "127.0.0.1:9"])
    assert code == 2
    assert "no Ray cluster at 127.0.0.1:9" in capsys.readouterr().err
    assert not (tmp_path / "panda_orientation" / "manifold.npz").exists()

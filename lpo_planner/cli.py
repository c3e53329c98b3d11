"""The ``lpo-planner`` command: a thin adapter over the core (ROS is imported only by the
subcommands that talk to the node: demo, publish-map).

Subcommands:
    bench-core   print the median time per call of the non-learned core on this machine
    bench        benchmark the planners and the OMPL peer on the committed problems (CSV,
                 tables, plots)
    demo         start the ROS node, publish held-out scenes, plan, check and draw the plans
    plan         plan one committed benchmark problem and print what happened
    make-tier    generate (or continue) the hard or foreign benchmark tier
    bench-report tables and plots of several bench runs' runs.csv together
    generate     write a scenario's data set (manifold set, scenes, distance-label inputs)
    publish-map  latch a committed scene's VoxelGrid for the node (a stand-in sensor pipeline)
    service-call print the exact ros2 service call for a committed problem
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lpo_planner.scenarios import SCENARIO_NAMES

_SCENARIO_HELP = "a scenario file's name: " + ", ".join(SCENARIO_NAMES)


def _print_rows(title: str, rows) -> None:
    print(f"\n{title}")
    print(f"{'operation':62s} {'median':>12s}  note")
    for row in rows:
        name, seconds = row[0], row[1]
        note = row[2] if len(row) > 2 else ""
        value = f"{seconds * 1e3:9.3f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:9.1f} us"
        print(f"{name:62s} {value:>12s}  {note}")


def cmd_bench_core(args: argparse.Namespace) -> int:
    import torch

    from lpo_planner.bench.collision_speed import collision_timings
    from lpo_planner.bench.core_speed import core_timings
    from lpo_planner.bench.sdf_speed import sdf_timings
    from lpo_planner.bench.timing import machine_description

    torch.set_num_threads(1)  # two threads on a busy 2-core machine run several times slower
    print(f"machine: {machine_description()}")
    _print_rows("kinematics, constraints, projection", core_timings())
    _print_rows("collision (Coal)", collision_timings())
    _print_rows("signed distance field", sdf_timings())
    return 0


def bench_scenarios(tiers: list[str]) -> list[str]:
    """The scenarios ``bench`` runs by default: those with a committed problem set of every tier
    in ``tiers`` (the UR5 has no hard or foreign tier), in ``SCENARIO_NAMES`` order."""
    from lpo_planner.scenarios.problems import problem_set_path

    return [s for s in SCENARIO_NAMES if all(problem_set_path(s, t).exists() for t in tiers)]


def cmd_bench(args: argparse.Namespace) -> int:

    import torch

    from lpo_planner.bench.planners import (
        DEFAULT_TIME_LIMIT_S,
        QUICK_PROBLEMS,
        QUICK_TIME_LIMIT_S,
        BenchConfig,
        run_benchmark,
    )
    from lpo_planner.bench.report import write_reports
    from lpo_planner.bench.timing import machine_description

    torch.set_num_threads(1)  # as bench-core: one thread on a busy 2-core machine
    problems = (
        args.problems if args.problems is not None else (QUICK_PROBLEMS if args.quick else 100)
    )
    limit = (
        args.time_limit
        if args.time_limit is not None
        else (QUICK_TIME_LIMIT_S if args.quick else DEFAULT_TIME_LIMIT_S)
    )
    scenarios = args.scenario or bench_scenarios(args.tier)
    if not scenarios:
        raise SystemExit(f"no scenario has committed problems of every tier {args.tier}")
    config = BenchConfig(
        scenarios=tuple(scenarios),
        rows=tuple(args.planner or ()),
        problems=problems,
        time_limit_s=limit,
        seeds=args.seeds,
        out_dir=Path(args.out),
        models_root=Path(args.models) if args.models else None,
        progress=not args.no_progress,
        resume=args.resume,
        tiers=tuple(args.tier),
    )
    result = run_benchmark(config)
    machine = machine_description()
    written = write_reports(result, machine)
    print(f"machine: {machine}")
    print(f"{len(result.records)} runs -> {result.csv_path}")
    for path in written:
        if path.suffix == ".md":
            print(f"\n{path}:\n" + path.read_text().split("\n\n", 1)[1])
        else:
            print(f"plot: {path}")
    return 0


def cmd_bench_compare(args: argparse.Namespace) -> int:
    from lpo_planner.bench.compare import compare_runs, comparison_table
    from lpo_planner.bench.planners import read_runs

    rows = compare_runs(read_runs(Path(args.before)), read_runs(Path(args.after)))
    if not rows:
        raise ValueError(
            f"{args.before} and {args.after} share no (scenario, row, problem, seed) run"
        )
    print(comparison_table(rows), end="")
    return 0


def cmd_bench_report(args: argparse.Namespace) -> int:
    import json

    from lpo_planner.bench.headline import HEADLINE_ROW, headline_table, overview_table
    from lpo_planner.bench.planners import BenchConfig, BenchResult, read_runs, write_runs
    from lpo_planner.bench.report import git_commit, write_reports
    from lpo_planner.bench.timing import machine_description

    records, limits, machines = [], set(), set()
    for name in args.runs:
        path = Path(name)
        records += read_runs(path)
        config = path.parent / "bench_config.json"
        if not config.is_file():
            raise ValueError(f"{path}: no bench_config.json beside it (the run's time limit)")
        recorded = json.loads(config.read_text())
        limits.add(recorded["time_limit_s"])
        machines.add(recorded.get("machine"))
    if len(limits) > 1:
        raise ValueError(f"the runs used different time limits ({sorted(limits)} s), not one")
    if not records:
        raise ValueError("the runs files hold no runs")
    config = BenchConfig(
        scenarios=tuple(dict.fromkeys(r.scenario for r in records)),
        problems=max(r.problem for r in records) + 1,
        time_limit_s=limits.pop(),
        out_dir=Path(args.out),
        tiers=tuple(dict.fromkeys(r.tier for r in records)),
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the machine the runs recorded (older runs did not: this one's, then)
    ran_on = machines.pop() if len(machines) == 1 else None
    machine = args.machine or ran_on or machine_description()
    for path in write_reports(BenchResult(config, records), machine, args.commit):
        print(f"wrote {path}")
    write_runs(out / "runs.csv", records)
    (out / "bench_config.json").write_text(
        json.dumps({"time_limit_s": config.time_limit_s, "machine": machine}) + "\n"
    )
    (out / "headline.md").write_text(
        f"# {HEADLINE_ROW} against its references\n\n- machine: {machine}\n"
        f"- commit: {args.commit or git_commit()}\n"
        f"- time limit: {config.time_limit_s:g} s\n\n"
        + headline_table(records)
        + "".join(
            f"\n## {tier} tier: solved/runs, mean (median) s, x CBiRRT2 on common successes\n\n"
            + overview_table(records, tier)
            for tier in config.tiers
        )
    )
    print(f"wrote {out / 'runs.csv'}, {out / 'headline.md'}")
    return 0


def cmd_model_card(args: argparse.Namespace) -> int:
    from lpo_planner.training import model_card

    for folder in args.folders:
        print(f"wrote {model_card.write(Path(folder))}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:

    from lpo_planner.ros.demo import (
        run_demo,
    )  # the demo drives the ROS node: the one ROS import of the CLI

    return run_demo(out_png=Path(args.out), time_limit_s=args.time_limit, seed=args.seed)


def cmd_publish_map(args: argparse.Namespace) -> int:
    from lpo_planner.ros.tools import publish_map

    return publish_map(
        args.scenario, args.problem, args.topic, args.subdivision, args.frame, args.duration
    )


def cmd_service_call(args: argparse.Namespace) -> int:
    from lpo_planner.ros.tools import service_call_text

    print(service_call_text(args.scenario, args.problem, args.planner, args.time, args.service))
    return 0


def cmd_check_scenario(args: argparse.Namespace) -> int:
    from lpo_planner.scenarios.definitions import load_scenario, scenario_from_spec
    from lpo_planner.scenarios.spec import read_scenario_file

    for target in args.scenario:
        is_file = target.endswith((".yaml", ".yml")) or Path(target).is_file()
        s = scenario_from_spec(read_scenario_file(target)) if is_file else load_scenario(target)
        held = s.spec.held_object
        print(
            f"{s.name} ({s.spec.path}): {s.robot.name}, {s.robot.nq} joints, "
            f"{len(s.robot.ee_frames)} arm(s); constraint {s.constraint.dim} rows, "
            f"condition {s.condition_dim} values; holds a {held.type} on {held.frame}; "
            f"{len(s.fixed_boxes)} fixtures; grid {s.grid.shape} of "
            f"{s.grid.resolution_m * 100:.2f} cm; latent {s.latent_dim}; "
            f"{len(s.envelope.radii_m)} envelope spheres"
        )
    return 0


def cmd_fit_envelope(args: argparse.Namespace) -> int:
    from lpo_planner.scenarios.spec import example_robot_data_share, resolve_file
    from lpo_planner.world.envelope_fit import fit_envelope_urdf

    urdf = resolve_file(args.urdf, Path.cwd())
    if not urdf.is_file():
        raise FileNotFoundError(f"--urdf: no such file {args.urdf!r}")
    dirs = [str(example_robot_data_share()), *args.package_dir]
    text, capsules = fit_envelope_urdf(urdf.read_text(), dirs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(
        f"<!-- Capsule envelope of {args.urdf}: lpo-planner fit-envelope -->\n{text}\n"
    )
    for link, cap in capsules.items():
        print(f"{link}: radius {cap.radius_m * 100:.1f} cm, segment {cap.length_m * 100:.1f} cm")
    print(f"wrote {args.out}")
    return 0


def cmd_make_problems(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from lpo_planner.scenarios.definitions import load_scenario
    from lpo_planner.scenarios.problems import load_problem_set, write_problem_set

    for name in args.scenario:
        scenario = load_scenario(name)
        with tqdm(total=args.n, desc=name, unit="problem") as bar:
            ps = write_problem_set(scenario, args.n, progress=lambda k, n: bar.update(1))
        print(
            f"{name}: {len(ps)} problems, "
            f"direct path collides in {ps.direct_path_collides.mean():.0%}, "
            f"{int((ps.replaced >= 0).sum())} replaced seeds"
        )
        load_problem_set(name)
    return 0


def cmd_make_tier(args: argparse.Namespace) -> int:
    import torch

    from lpo_planner.bench.tier_generation import generate_tier

    torch.set_num_threads(1)
    for name in args.scenario:
        kept = generate_tier(name, args.tier, args.n, Path(args.models) if args.models else None)
        print(f"{name} {args.tier}: {kept} problems")
    return 0


def cmd_check_problems(args: argparse.Namespace) -> int:

    import torch

    from lpo_planner.bench.solvability import replace_unsolvable

    torch.set_num_threads(1)
    made = replace_unsolvable(
        args.scenario,
        args.problems,
        args.time_limit,
        tuple(args.planner),
        Path(args.models) if args.models else None,
        replace=args.replace,
    )
    for rep in made:
        print(f"replaced {rep.scenario} #{rep.index}: seed {rep.old_seed} -> {rep.new_seed}")
    return 0


GENERATE_DEFAULTS = {"size": 10_000, "scenes": 500}
"""``generate`` settings when neither the command line nor the scenario's recipe gives them."""
RECIPE_EXEMPT = {
    "scenario",
    "data",
    "out",
    "recipe",
    "func",
    "command",
    "known_settings",
    "allow_dirty",
    "ray",
}
"""Arguments that are not recipe settings."""


def _recipe(args: argparse.Namespace):
    """The scenario's recipe (``--recipe`` or ``config/training/<scenario>.yaml``), or None
    (``--recipe none``, or no recipe for the scenario)."""
    from lpo_planner.training.recipe import load_recipe, recipes_dir

    if args.recipe == "none":
        return None
    path = Path(args.recipe) if args.recipe else recipes_dir() / f"{args.scenario}.yaml"
    if not path.is_file():
        if args.recipe:
            raise FileNotFoundError(f"recipe {path} not found")
        return None
    return load_recipe(path, args.known_settings)


def _with_settings(
    args: argparse.Namespace, settings: dict, force: bool = False, skip_schedules: bool = False
) -> argparse.Namespace:
    """``args`` with recipe ``settings`` filled in where the command line gave none (``force``:
    everywhere); ``skip_schedules`` keeps the step counts and patience out (``--quick``)."""
    out = argparse.Namespace(**vars(args))
    for key, value in settings.items():
        if skip_schedules and (
            key.endswith("_steps") and key != "validity_newton_steps" or key.endswith("_patience")
        ):
            continue
        given = getattr(args, key, None)
        if force or given is None or given is False:
            setattr(out, key, list(value) if isinstance(value, (list, tuple)) else value)
    return out


def cmd_generate(args: argparse.Namespace) -> int:

    from lpo_planner.training.generate import GenerateConfig, default_workers, generate

    recipe = _recipe(args)
    args = _with_settings(args, recipe.generate if recipe else {})
    args = _with_settings(
        args, {k: v for k, v in GENERATE_DEFAULTS.items() if getattr(args, k) is None}
    )
    config = GenerateConfig(
        scenario=args.scenario,
        out_dir=Path(args.out),
        size=args.size,
        scenes=args.scenes,
        test_scenes=args.test_scenes,
        seed=args.seed,
        workers=default_workers() if args.workers is None else args.workers,
        labels_per_class=args.labels_per_class,
        progress=not args.no_progress,
        ray=args.ray is not None,
        ray_address=args.ray or None,
    )
    try:
        result = generate(config)
    except KeyboardInterrupt:
        print(
            "lpo-planner: interrupted; the files written so far are complete, rerun to resume",
            file=sys.stderr,
        )
        return 130
    t = result.timings_s
    print(
        f"{result.out_dir}: manifold {'written' if result.manifold_written else 'kept'} "
        f"({t['manifold']:.1f} s), "
        f"{result.scenes_written} scenes written, "
        f"{result.scenes_skipped} kept ({t['scenes']:.1f} s); "
        f"total {t['total']:.1f} s"
    )
    if result.short_scenes:
        print(
            f"{len(result.short_scenes)} scenes hold fewer labels than asked for "
            "(see metadata.json)"
        )
    for line in result.failed_scenes:
        print(f"lpo-planner: failed: {line}", file=sys.stderr)
    return 0 if result.success else 1


def cmd_train(args: argparse.Namespace) -> int:
    import torch

    from lpo_planner.scenarios.definitions import load_scenario
    from lpo_planner.training.common import pick_device
    from lpo_planner.training.pipeline import train_scenario

    runs = train_runs(args)
    pick_device(args.device)  # a device torch cannot use is named before anything else
    torch.set_num_threads(args.threads)
    scenario = load_scenario(args.scenario)
    data = (
        Path(args.data) / args.scenario
        if (Path(args.data) / args.scenario).is_dir()
        else Path(args.data)
    )
    _refuse_dirty_shipping(Path(args.out), args.allow_dirty)
    # settings first (above), so that a bad one is named before a missing data set
    if not (data / "manifold.npz").is_file():
        raise FileNotFoundError(
            f"{data}: no manifold.npz "
            f"(run: lpo-planner generate --scenario {args.scenario} --out DIR)"
        )
    for cfg, only in runs:
        card = train_scenario(scenario, data, Path(args.out), only, cfg)
        print(
            json.dumps(
                {k: v.get("held_out") for k, v in card["networks"].items()},
                indent=2,
                default=float,
            )
        )
    return 0


def train_runs(args: argparse.Namespace) -> list[tuple]:
    """Every training run of a ``train`` command line, as (``TrainConfig``, networks): the
    networks with the recipe's settings, then (when ``--only`` is not given) each extra head."""
    recipe = _recipe(args)
    base = _with_settings(args, recipe.train if recipe else {}, skip_schedules=args.quick)
    runs = [train_config(base)]
    if recipe and not args.only:
        runs += [
            train_config(_with_settings(base, head, force=True, skip_schedules=args.quick))
            for head in recipe.extra_heads.values()
        ]
    return runs


def _refuse_dirty_shipping(out: Path, allow_dirty: bool) -> None:
    """Refuse to train into the repository's ``models/`` from a tree with uncommitted changes: a
    shipped model's card must name the code that made it."""
    from lpo_planner.training.generate import code_version

    shipped = Path(__file__).resolve().parents[1] / "models"
    inside = out.resolve() == shipped or shipped in out.resolve().parents
    if inside and not allow_dirty and code_version().endswith("-dirty"):
        raise ValueError(
            f"{out} holds shipped models and the source tree has uncommitted changes "
            f"({code_version()}): commit first, train into another folder, or pass --allow-dirty"
        )


def train_config(args: argparse.Namespace):
    """The ``TrainConfig`` and the networks to train (``only``) of ``train`` arguments.

    Raises:
        ValueError: a setting out of range or settings that do not go together.
    """
    from lpo_planner.training.pipeline import NETWORKS, TrainConfig

    cfg = TrainConfig(workers=args.workers, device=args.device)
    if args.validity_labels_per_class is not None:
        if args.validity_labels_per_class < 1:
            raise ValueError(
                f"--validity-labels-per-class must be >= 1, got {args.validity_labels_per_class}"
            )
        cfg.validity_labels_per_class = args.validity_labels_per_class
    cfg.cvae.seed = cfg.validity.seed = cfg.distance.seed = args.seed
    if args.quick:  # a small run: checks the pipeline end to end in minutes
        cfg.cvae.steps, cfg.cvae.warmup_steps, cfg.cvae.val_every = 2000, 500, 250
        cfg.validity.steps = cfg.distance.steps = 300
        cfg.validity.val_every = cfg.distance.val_every = 100
    for attr, section in (
        ("cvae_steps", cfg.cvae),
        ("validity_steps", cfg.validity),
        ("distance_steps", cfg.distance),
    ):
        if getattr(args, attr) is not None:
            section.steps = getattr(args, attr)
    if args.validity_patience is not None:
        if args.validity_patience < 1:
            raise ValueError(f"--validity-patience must be >= 1, got {args.validity_patience}")
        cfg.validity.patience = args.validity_patience
    for attr, section in (
        ("validity_features", cfg.validity),
        ("distance_features", cfg.distance),
    ):
        if getattr(args, attr) is not None:
            section.features = getattr(args, attr)
    for attr, section in (("cvae_hidden", cfg.cvae), ("validity_hidden", cfg.validity)):
        sizes = getattr(args, attr)
        if sizes is not None:
            if min(sizes) < 1:
                raise ValueError(f"--{attr.replace('_', '-')} sizes must be >= 1, got {sizes}")
            section.hidden = tuple(sizes)
    if args.cvae_beta is not None:
        cfg.cvae.beta_max = args.cvae_beta
    if args.cvae_latent is not None:
        if args.cvae_latent < 1:
            raise ValueError(f"--cvae-latent must be >= 1, got {args.cvae_latent}")
        cfg.cvae.latent_dim = args.cvae_latent
    if args.encoder is not None:
        cfg.validity.encoder = cfg.distance.encoder = args.encoder
    if args.paper_heads:
        cfg.validity.decoded_input = cfg.distance.decoded_input = False
    if args.validity_newton_steps is not None:
        if args.validity_newton_steps < 0:
            raise ValueError(
                f"--validity-newton-steps must be >= 0, got {args.validity_newton_steps}"
            )
        if args.validity_newton_steps and args.paper_heads:
            raise ValueError(
                "--validity-newton-steps needs the D(z, c) heads (drop --paper-heads)"
            )
        cfg.validity.newton_steps = args.validity_newton_steps
    if args.validity_sphere_input:
        if not cfg.validity.newton_steps:
            raise ValueError("--validity-sphere-input needs --validity-newton-steps > 0")
        cfg.validity.sphere_input = True
    if args.distance_loss is not None:
        cfg.distance.loss = args.distance_loss
    if args.cvae_steps is not None:
        cfg.cvae.warmup_steps = min(cfg.cvae.warmup_steps, args.cvae_steps // 3)
    return cfg, tuple(args.only) if args.only else NETWORKS


def cmd_evaluate(args: argparse.Namespace) -> int:

    from lpo_planner.scenarios.definitions import load_scenario
    from lpo_planner.training.pipeline import evaluate_shipped

    scenario = load_scenario(args.scenario)
    metrics = evaluate_shipped(
        scenario,
        Path(args.models) / args.scenario,
        Path(args.data) if args.data else None,
        n_scenes=args.scenes,
        seed=args.seed,
    )
    print(json.dumps(metrics, indent=2, default=float))
    return 0


def _save_plan(path: str, result, scenario_name: str, problem: int) -> None:
    """Write the timed path of a plan result to .npz or .json (by suffix)."""
    import json

    import numpy as np

    traj = result.trajectory
    data = {
        "scenario": scenario_name,
        "problem": problem,
        "planner": result.planner,
        "status": result.status.value,
        "message": result.message,
        "planning_time_s": result.planning_time_s,
        "path": result.path,
        "joint_names": list(traj.joint_names) if traj is not None else [],
        "times_s": traj.times_s if traj is not None else np.empty(0),
        "positions": traj.positions if traj is not None else np.empty((0, result.path.shape[1])),
        "velocities": traj.velocities if traj is not None else np.empty((0, result.path.shape[1])),
        "accelerations": traj.accelerations
        if traj is not None
        else np.empty((0, result.path.shape[1])),
    }
    out = Path(path)
    if out.suffix == ".json":
        out.write_text(
            json.dumps(
                {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in data.items()}
            )
        )
    elif out.suffix == ".npz":
        np.savez_compressed(out, **{k: np.asarray(v) for k, v in data.items()})
    else:
        raise ValueError(f"--out must end in .npz or .json, got {path!r}")


def cmd_plan(args: argparse.Namespace) -> int:
    import dataclasses

    from lpo_planner.planning import PLANNERS
    from lpo_planner.scenarios.definitions import load_scenario
    from lpo_planner.scenarios.problems import load_problem

    if args.planner not in PLANNERS:
        raise ValueError(f"unknown planner {args.planner!r}; known: {', '.join(sorted(PLANNERS))}")
    if args.out is not None and not args.out.endswith((".npz", ".json")):
        raise ValueError(f"--out must end in .npz or .json, got {args.out!r}")
    scenario = load_scenario(args.scenario)
    problem = load_problem(scenario, args.problem)
    kwargs = {}
    if args.interval is not None:
        if "interval" in {f.name for f in dataclasses.fields(PLANNERS[args.planner].options_type)}:
            kwargs["interval"] = args.interval
        else:
            print(f"note: --interval is for the LPO planner; {args.planner} ignores it")
    from lpo_planner.planning.factory import LEARNED_PLANNERS, planner_for_problem

    if args.validity_head != "default":
        if args.planner in LEARNED_PLANNERS and "validity" in LEARNED_PLANNERS[args.planner]:
            kwargs["validity_head"] = args.validity_head
        else:
            print(
                "note: --validity-head is for the planners with a validity network; "
                f"{args.planner} ignores it"
            )

    planner = planner_for_problem(args.planner, scenario, problem, args.models, **kwargs)
    result = planner.plan(
        problem.start,
        problem.goal,
        problem.condition,
        time_limit_s=args.time_limit,
        seed=args.seed,
    )
    print(
        f"{args.scenario} problem {args.problem}, planner {result.planner}, seed {args.seed}, "
        f"time limit {args.time_limit:g} s"
    )
    print(f"status:   {result.status.value} ({result.message})")
    print(
        f"times:    planning {result.planning_time_s:.3f} s = "
        f"search {result.search_time_s:.3f} s + "
        f"check {result.check_time_s:.3f} s + shortcut/timing {result.shortcut_time_s:.3f} s"
        + (
            f" (setup {result.setup_time_s:.3f} s, outside the limit)"
            if result.setup_time_s >= 1e-3
            else ""
        )
    )
    print(
        f"counts:   {result.iterations} iterations, trees {list(result.tree_sizes)}, "
        f"{result.replans} replans, "
        f"{result.moved_waypoints} moved waypoints ({result.moves_succeeded} succeeded)"
    )
    if result.success:
        print(
            f"path:     {len(result.path)} waypoints, {result.path_length_rad:.3f} rad "
            f"(search path {result.raw_path_length_rad:.3f} rad, {result.shortcuts} of "
            f"{result.shortcut_attempts} shortcuts)"
        )
        if result.trajectory is not None:
            check = result.trajectory.check_limits()
            print(
                f"timing:   {result.trajectory.duration_s:.3f} s, "
                f"peak velocity {check.max_velocity_ratio:.0%} "
                f"and acceleration {check.max_acceleration_ratio:.0%} of the limits"
            )
    if args.out is not None:
        _save_plan(args.out, result, args.scenario, args.problem)
        print(f"saved:    {args.out}")
    return 0 if result.success else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lpo-planner", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "bench-core", help="time the non-learned core (FK, constraints, projection, Coal, SDF)"
    )
    p.set_defaults(func=cmd_bench_core)
    p = sub.add_parser("bench", help="benchmark the planners (and OMPL) on the committed problems")
    p.add_argument(
        "--scenario",
        nargs="+",
        default=None,
        help="scenarios (default: every scenario with committed problems of every chosen tier)",
    )
    p.add_argument(
        "--planner",
        nargs="+",
        default=None,
        help=(
            "rows: labels (e.g. lcbirrt_lpo_i5) or planner names "
            "(lcbirrt_lpo: all intervals); default all"
        ),
    )
    p.add_argument(
        "--problems",
        type=int,
        default=None,
        help="problems per scenario (default 100; --quick 10)",
    )
    p.add_argument(
        "--time-limit", type=float, default=None, help="seconds per run (default 60; --quick 5)"
    )
    p.add_argument("--seeds", type=int, default=1, help="seeds per problem (default 1)")
    p.add_argument(
        "--tier",
        nargs="+",
        default=["standard"],
        choices=("standard", "hard", "foreign"),
        help="problem tiers (default standard; hard: narrow passages; foreign: unseen scenes)",
    )
    p.add_argument("--out", default="bench_results", help="output folder (default bench_results/)")
    p.add_argument("--quick", action="store_true", help="10 problems per scenario, 5 s limit")
    p.add_argument(
        "--models",
        default=None,
        help="models root for the learned planners (default: the shipped models/)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--resume",
        action="store_true",
        help=(
            "keep the runs already in OUT/runs.csv and run only the missing ones (same time limit)"
        ),
    )
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser(
        "check-scenario",
        help="read and build scenarios (names, or scenario files): errors name file and key",
    )
    p.add_argument("scenario", nargs="+", help="scenario names or paths of .yaml files")
    p.set_defaults(func=cmd_check_scenario)
    p = sub.add_parser(
        "fit-envelope",
        help="write a URDF whose links carry capsules fitted around their collision geometry",
    )
    p.add_argument("--urdf", required=True, help="the robot (or example-robot-data:<path>)")
    p.add_argument("--out", required=True, help="the capsule URDF to write (envelope_urdf)")
    p.add_argument("--package-dir", action="append", default=[], help="package:// root")
    p.set_defaults(func=cmd_fit_envelope)
    p = sub.add_parser("make-problems", help="(re)write the committed benchmark problem sets")
    p.add_argument("--scenario", nargs="+", default=list(SCENARIO_NAMES))
    p.add_argument("--n", type=int, default=100, help="problems per scenario (default 100)")
    p.set_defaults(func=cmd_make_problems)
    p = sub.add_parser(
        "make-tier",
        help="generate (or continue) the hard or foreign tier: screened, solvable problems",
    )
    p.add_argument("--scenario", nargs="+", default=list(SCENARIO_NAMES))
    p.add_argument("--tier", required=True, choices=("hard", "foreign"))
    p.add_argument("--n", type=int, default=50, help="problems per scenario (default 50)")
    p.add_argument("--models", default=None, help="models root (default: the shipped models/)")
    p.set_defaults(func=cmd_make_tier)
    p = sub.add_parser(
        "check-problems",
        help="check that committed problems are solvable; replace those none solves",
    )
    p.add_argument("--scenario", required=True, choices=SCENARIO_NAMES)
    p.add_argument("--problems", type=int, nargs="+", required=True, help="problem indices")
    p.add_argument(
        "--time-limit", type=float, default=60.0, help="seconds per planner (default 60)"
    )
    p.add_argument(
        "--planner",
        nargs="+",
        default=["cbirrt2", "lcbirrt_lpo", "ompl_rrtconnect"],
        help="planners tried in turn (default cbirrt2 lcbirrt_lpo ompl_rrtconnect)",
    )
    p.add_argument(
        "--replace",
        action="store_true",
        help="redraw each problem none solves and record it in problem_sets/replacements.json",
    )
    p.add_argument(
        "--models", default=None, help="models root for the learned planners (default: shipped)"
    )
    p.set_defaults(func=cmd_check_problems)

    p = sub.add_parser("train", help="train a scenario's networks from a generated data set")
    p.add_argument("--scenario", required=True)
    p.add_argument(
        "--data",
        required=True,
        help="data folder (the --out of generate, or its scenario subfolder)",
    )
    p.add_argument("--out", required=True, help="model folder, e.g. models/panda_orientation")
    p.add_argument(
        "--only", nargs="+", choices=["cvae", "validity", "distance"], help="train only these"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="processes for validity labels")
    p.add_argument(
        "--device",
        default="auto",
        help="auto (a CUDA GPU when torch sees one, else the CPU), cpu, cuda or cuda:N",
    )
    p.add_argument("--quick", action="store_true", help="short schedules, to check the pipeline")
    p.add_argument("--cvae-steps", type=int, help="CVAE optimiser steps (default 30000)")
    p.add_argument("--validity-steps", type=int, help="validity network steps (default 3000)")
    p.add_argument(
        "--validity-patience",
        type=int,
        help=(
            "validations (every 200 steps) without a better validation error before the validity "
            "network stops early (default 5)"
        ),
    )
    p.add_argument(
        "--validity-labels-per-class",
        type=int,
        help=(
            "valid and invalid labels per training scene (default 100, the reference's; "
            "test scenes keep 100)"
        ),
    )
    p.add_argument("--distance-steps", type=int, help="distance network steps (default 4000)")
    p.add_argument(
        "--cvae-hidden", type=int, nargs="+", help="CVAE hidden layer sizes (default 512 512)"
    )
    p.add_argument(
        "--validity-hidden",
        type=int,
        nargs="+",
        help="validity head hidden layer sizes (default 256 256 256)",
    )
    p.add_argument(
        "--cvae-beta",
        type=float,
        help="KL weight before the z_dim/x_dim scaling (default 0.1, the reference's)",
    )
    p.add_argument(
        "--cvae-latent", type=int, help="size of z (default: the scenario's n - l, the paper's)"
    )
    p.add_argument(
        "--validity-features",
        type=int,
        help="voxel-encoder feature size (default 4, the reference's)",
    )
    p.add_argument(
        "--distance-features", type=int, help="SDF-encoder feature size (default 16, the paper's)"
    )
    p.add_argument(
        "--encoder",
        choices=["conv", "mlp"],
        help="grid encoders: conv (default, compact) or mlp (the paper's)",
    )
    p.add_argument(
        "--paper-heads",
        action="store_true",
        help=(
            "validity/distance heads on (z, c, grid features) only, as the paper "
            "(default: also D(z, c))"
        ),
    )
    p.add_argument(
        "--validity-newton-steps",
        type=int,
        help=(
            "the validity head also takes the iterate after this many Newton steps of the "
            "projection from D(z, c) (default 0: none; our addition)"
        ),
    )
    p.add_argument(
        "--validity-sphere-input",
        action="store_true",
        help=(
            "the validity head also takes the joint poses and envelope sphere clearances in the "
            "scene's SDF at that iterate (needs --validity-newton-steps; our addition)"
        ),
    )
    p.add_argument(
        "--distance-loss",
        choices=["mse", "l1"],
        default=None,
        help="distance network loss: mse (the paper's) or l1 (the mean absolute error)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help=(
            "torch CPU threads (default 1: on a busy 2-core machine "
            "more threads run several times slower)"
        ),
    )
    p.add_argument(
        "--recipe",
        default=None,
        help=(
            "training recipe YAML (default: config/training/SCENARIO.yaml, the shipped models'; "
            "'none': flags and built-in defaults only)"
        ),
    )
    p.add_argument(
        "--allow-dirty",
        action="store_true",
        help="train into the shipped models/ even from a tree with uncommitted changes",
    )
    p.set_defaults(func=cmd_train)
    train_parser = p
    p = sub.add_parser("evaluate", help="score the shipped models on held-out test scenes")
    p.add_argument("--scenario", required=True)
    p.add_argument("--models", default="models", help="models root (default models/)")
    p.add_argument(
        "--data", help="a generated data folder with test scenes (default: generate a fresh set)"
    )
    p.add_argument("--scenes", type=int, default=100, help="test scenes to score (default 100)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_evaluate)
    p = sub.add_parser("plan", help="plan one committed benchmark problem")
    p.add_argument("--scenario", required=True, help=_SCENARIO_HELP)
    p.add_argument(
        "--problem", type=int, default=0, help="index into the committed problem set (default 0)"
    )
    p.add_argument(
        "--planner", default="cbirrt2", help="registered planner name (default cbirrt2)"
    )
    p.add_argument(
        "--interval",
        type=int,
        default=None,
        help="LPO check interval (the LPO planner only; other planners ignore it and say so)",
    )
    p.add_argument(
        "--validity-head",
        default="default",
        help=(
            "the learned planners' validity network: default, or geometry (the dual-arm models' "
            "more accurate, slower head)"
        ),
    )
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds (default 60)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", default=None, help="save the timed path to FILE (.npz or .json)")
    p.add_argument(
        "--models",
        default=None,
        help="models root for the learned planners (default: the shipped models/)",
    )
    p.set_defaults(func=cmd_plan)
    p = sub.add_parser(
        "demo", help="start the node, publish held-out scenes, plan, check, draw (PNG)"
    )
    p.add_argument("--seed", type=int, default=1, help="planner seed (default 1)")
    p.add_argument(
        "--time-limit", type=float, default=20.0, help="planning time per request, s (default 20)"
    )
    p.add_argument(
        "--out", default="demo_plan.png", help="picture of the plans (default demo_plan.png)"
    )
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser(
        "publish-map", help="latch a committed scene's VoxelGrid for the node (a stand-in sensor)"
    )
    p.add_argument("--scenario", default="panda_orientation", choices=SCENARIO_NAMES)
    p.add_argument("--problem", type=int, default=3, help="committed problem index (default 3)")
    p.add_argument("--topic", default="voxel_map")
    p.add_argument(
        "--subdivision", type=int, default=4, help="map cell = model cell / this (default 4)"
    )
    p.add_argument("--frame", default="world")
    p.add_argument(
        "--duration", type=float, default=0.0, help="stop after this many s (default: Ctrl-C)"
    )
    p.set_defaults(func=cmd_publish_map)
    p = sub.add_parser("service-call", help="print the ros2 service call of a committed problem")
    p.add_argument("--scenario", default="panda_orientation", choices=SCENARIO_NAMES)
    p.add_argument("--problem", type=int, default=3)
    p.add_argument("--planner", default="")
    p.add_argument("--time", type=float, default=10.0, help="allowed_planning_time, s")
    p.add_argument("--service", default="/plan_path")
    p.set_defaults(func=cmd_service_call)
    p = sub.add_parser(
        "bench-compare", help="paired comparison of two bench runs (before / after a change)"
    )
    p.add_argument("before", help="runs.csv of the first run")
    p.add_argument("after", help="runs.csv of the second run")
    p.set_defaults(func=cmd_bench_compare)
    p = sub.add_parser(
        "bench-report", help="tables and plots of one or more bench runs (e.g. one per process)"
    )
    p.add_argument("runs", nargs="+", help="runs.csv files (same time limit)")
    p.add_argument("--out", required=True, help="folder for the tables and plots")
    p.add_argument("--machine", default=None, help="machine line (default: this machine's)")
    p.add_argument(
        "--commit", default=None, help="commit the runs were made at (default: this checkout's)"
    )
    p.set_defaults(func=cmd_bench_report)
    p = sub.add_parser(
        "model-card", help="write MODEL_CARD.md of model folders from their model_card.json"
    )
    p.add_argument("folders", nargs="+", help="model folders, e.g. models/panda_dual")
    p.set_defaults(func=cmd_model_card)
    p = sub.add_parser(
        "generate", help="write a scenario's data set into OUT/SCENARIO/ (resumes what exists)"
    )
    p.add_argument("--scenario", required=True, help=_SCENARIO_HELP)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--size",
        type=int,
        default=None,
        help="manifold configurations (default: the recipe's, else 10000)",
    )
    p.add_argument(
        "--scenes",
        type=int,
        default=None,
        help="training scenes (default: the recipe's, else 500)",
    )
    p.add_argument(
        "--test-scenes",
        type=int,
        default=100,
        help="test scenes = benchmark problems (default 100)",
    )
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: every core)"
    )
    p.add_argument(
        "--labels-per-class",
        type=int,
        default=100,
        help="colliding and free distance labels per scene (default 100 each)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help=(
            "run the work as Ray tasks: on the cluster at ADDRESS (ray start --head prints it; "
            "auto: this machine's cluster), or without ADDRESS on a local Ray instance of "
            "--workers CPUs; same data as without --ray"
        ),
    )
    p.add_argument(
        "--recipe",
        default=None,
        help=(
            "training recipe YAML (default: config/training/SCENARIO.yaml, the shipped models'; "
            "'none': flags and built-in defaults only)"
        ),
    )
    p.set_defaults(func=cmd_generate)
    known = {
        name: {a.dest for a in q._actions} - RECIPE_EXEMPT - {"help"}
        for name, q in (("generate", p), ("train", train_parser))
    }
    for q in (p, train_parser):
        q.set_defaults(known_settings=known)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"lpo-planner: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

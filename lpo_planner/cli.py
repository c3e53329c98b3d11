"""The ``lpo-planner`` command: a thin adapter over the core (no ROS import here).

Subcommands:
    bench-core   print the median time per call of the non-learned core on this machine
    demo         the strongest end-to-end demonstration the code has so far
"""

from __future__ import annotations

import argparse
import sys


def _print_rows(title: str, rows) -> None:
    print(f"\n{title}")
    print(f"{'operation':62s} {'median':>12s}  note")
    for row in rows:
        name, seconds = row[0], row[1]
        note = row[2] if len(row) > 2 else ""
        value = f"{seconds * 1e3:9.3f} ms" if seconds >= 1e-3 else f"{seconds * 1e6:9.1f} us"
        print(f"{name:62s} {value:>12s}  {note}")


def cmd_bench_core(args: argparse.Namespace) -> int:
    from .bench.collision_speed import collision_timings
    from .bench.core_speed import core_timings
    from .bench.sdf_speed import sdf_timings
    from .bench.timing import machine_description

    print(f"machine: {machine_description()}")
    _print_rows("kinematics, constraints, projection", core_timings())
    _print_rows("collision (Coal)", collision_timings())
    _print_rows("signed distance field", sdf_timings())
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(seed=args.seed)


def cmd_make_problems(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .problems import load_problem_set, write_problem_set
    from .scenarios import load_scenario

    for name in args.scenario:
        scenario = load_scenario(name)
        with tqdm(total=args.n, desc=name, unit="problem") as bar:
            ps = write_problem_set(scenario, args.n, progress=lambda k, n: bar.update(1))
        print(f"{name}: {len(ps)} problems, direct path collides in {ps.direct_path_collides.mean():.0%}, "
              f"{int((ps.replaced >= 0).sum())} replaced seeds")
        load_problem_set(name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lpo-planner", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("bench-core", help="time the non-learned core (FK, constraints, projection, Coal, SDF)")
    p.set_defaults(func=cmd_bench_core)
    p = sub.add_parser("make-problems", help="(re)write the committed benchmark problem sets")
    p.add_argument("--scenario", nargs="+", default=["panda_orientation", "panda_dual", "panda_dual_orientation"])
    p.add_argument("--n", type=int, default=100, help="problems per scenario (default 100)")
    p.set_defaults(func=cmd_make_problems)
    p = sub.add_parser("demo", help="run the demonstration")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(func=cmd_demo)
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

"""Why LPO's edge repairs fail: where path-check edges collide and at which stage repairs stop.

usage: python benchmarks/lpo_repairs/diagnose.py SCENARIO FIRST LAST [INTERVAL [OPTIONS-JSON]]

Plans committed problems FIRST..LAST-1 with LCBiRRT-LPO (seed 0, 5 s) and wraps, without
changing them, the planner's edge check, MoveNodeZ and edge repair to count:
- path-check edges (CheckPathValid) that fail by collision: their length, how far the discrete
  geodesic got before the collision, and how many start at a tree root (the start or goal);
- edge repairs (Algorithm 2, lines 8-13) by the stage at which they stopped;
- how far MoveNodeZ moved each interpolant in q, and how much of that is the CVAE's own
  reconstruction jump ||proj(D(E(q_j))) - q_j||.
Timings are not measured here (the wrappers add work).
"""

from __future__ import annotations

import collections
import json
import sys

import numpy as np
import torch

from lpo_planner.planning import lcbirrt
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario


class Recorder:
    def __init__(self) -> None:
        self.in_check = self.in_repair = False
        self.repairs: collections.Counter = collections.Counter()
        self.collisions: list[tuple[float, float, bool]] = []  # (edge length, walked, from a root) rad
        self.recon_jump: list[float] = []
        self.move_jump: list[float] = []
        self.roots = np.zeros((0, 1))
        self.points: list | None = None
        self.current_q = np.zeros(0)

    def install(self, cls: type) -> None:
        motion_valid, edge, move, repair, check = (lcbirrt.motion_valid, cls._edge, cls._move_node_z,
                                                   cls._repair_edge, cls._check_path)
        rec = self

        def motion_valid_w(checker, project, a, b, *args, **kwargs):
            result = motion_valid(checker, project, a, b, *args, **kwargs)
            if rec.in_check and not rec.in_repair and not result.valid and "collision" in result.reason:
                w = result.waypoints
                walked = float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()) if len(w) > 1 else 0.0
                from_root = bool(np.min(np.linalg.norm(rec.roots - a, axis=1)) < 1e-9)
                rec.collisions.append((float(np.linalg.norm(b - a)), walked, from_root))
            return result

        def move_w(self, z, ctx, *rest):
            if rec.in_repair:
                q_j = self._bound.decode(z)[0]  # z = E(q_j); its decode, projected, is the jump
                q_rec, ok = ctx.project(q_j)
                rec.recon_jump.append(float(np.linalg.norm(q_rec - rec.current_q)) if ok else np.nan)
            q, z_new = move(self, z, ctx, *rest)
            if rec.in_repair and q is not None:
                rec.move_jump.append(float(np.linalg.norm(q - rec.current_q)))
            return q, z_new

        def interpolate_w(self, a, b, ctx):
            points = interpolate(self, a, b, ctx)
            rec.points = points
            return points

        def repair_w(self, tree, i_parent, i, ctx):
            rec.in_repair, rec.points = True, None
            calls = {"edges": 0, "moves": 0}

            def counting_edge(a, b, c):
                calls["edges"] += 1
                return edge(self, a, b, c)

            def counting_move(z, c, *rest):
                calls["moves"] += 1
                rec.current_q = rec.points[calls["moves"] - 1]
                return move_w(self, z, c, *rest)

            self._edge, self._move_node_z = counting_edge, counting_move
            try:
                ok = repair(self, tree, i_parent, i, ctx)
            finally:
                del self._edge, self._move_node_z
                rec.in_repair = False
            if ok:
                rec.repairs["repaired"] += 1
            elif rec.points is None:
                rec.repairs["interpolation failed"] += 1
            elif calls["moves"] > calls["edges"]:
                rec.repairs["MoveNodeZ failed"] += 1
            elif calls["edges"] == 1 and calls["moves"] == 1:
                rec.repairs["first sub-edge (parent -> first moved interpolant) failed"] += 1
            elif calls["edges"] > len(rec.points):
                rec.repairs["last sub-edge (-> child) failed"] += 1
            else:
                rec.repairs["a later sub-edge failed"] += 1
            return ok

        def check_w(self, *args, **kwargs):
            rec.in_check = True
            try:
                return check(self, *args, **kwargs)
            finally:
                rec.in_check = False

        interpolate = cls._interpolate_q
        lcbirrt.motion_valid = motion_valid_w
        cls._interpolate_q, cls._repair_edge, cls._check_path = interpolate_w, repair_w, check_w


def main() -> None:
    scenario_name, first, last = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    interval = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    options = json.loads(sys.argv[5]) if len(sys.argv) > 5 else {}
    torch.set_num_threads(1)
    scenario, problems = load_scenario(scenario_name), load_problem_set(scenario_name)
    rec = Recorder()
    rec.install(lcbirrt.LCBiRRT)
    replans = 0
    for k in range(first, last):
        problem = load_problem(scenario, k, problems)
        planner = planner_for_problem("lcbirrt_lpo", scenario, problem, None, interval=interval, **options)
        rec.roots = np.stack([problem.start, problem.goal])
        result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=5.0, seed=0)
        replans += result.replans
        print(f"problem {k}: {result.status.value}, {result.replans} replans, "
              f"{result.moves_succeeded}/{result.moved_waypoints} moves", flush=True)
    c = np.array(rec.collisions)
    print(f"\n{scenario_name}, problems {first}-{last - 1}, LCBiRRT-LPO interval {interval} {options}: {replans} replans")
    print(f"path-check edges failing by collision: {len(c)}; length median {np.median(c[:, 0]):.2f} rad; "
          f"walked before the collision: median {np.median(c[:, 1]):.3f} rad, "
          f"{np.mean(c[:, 1] < 0.05):.0%} collide at the first 0.05 rad step; "
          f"{np.mean(c[:, 2]):.0%} start at a root, {np.mean((c[:, 2] > 0) & (c[:, 1] < 0.05)):.0%} both")
    total = sum(rec.repairs.values())
    print(f"edge repairs: {total}")
    for stage, n in rec.repairs.most_common():
        print(f"  {stage}: {n} ({n / max(1, total):.0%})")
    print(f"interpolant -> proj(D(E(q_j))) (reconstruction jump): median {np.nanmedian(rec.recon_jump):.2f} rad; "
          f"interpolant -> moved configuration: median {np.median(rec.move_jump):.2f} rad "
          f"(interpolant spacing 0.25 rad)")


if __name__ == "__main__":
    main()

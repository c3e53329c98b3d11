"""How much of a validity label an exact check can tell before the projection finishes.

A validity label (REFERENCE section 3) says whether proj(D(z, c)) is valid: projection
converged, within limits, free of self and scene collision under Coal. This script scores, on
the test scenes' cached labels, exact predictors that stop early: the decode D(z, c) itself
(clipped to the limits) and the iterate after k = 1, 2, 3 Newton steps of the projection
(paper eq. 1), each checked exactly. The validity network sees z, c, D(z, c) and the scene.

Usage (the data folder must hold the validity-label cache written with these models' CVAE):
    python benchmarks/validity_labels/predictors.py SCENARIO MODELS_DIR DATA_DIR [N_SCENES]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario
from lpo_planner.training.scene_data import load_scene_set


def main(scenario_name: str, models_dir: Path, data_dir: Path, n_scenes: int) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(scenario_name)
    models = load_models(models_dir, scenario)
    scenes = load_scene_set(data_dir, "test", n_scenes)
    labels = np.load(data_dir / "validity_test.npz")
    offsets = np.concatenate([[0], np.cumsum(labels["counts"])])
    lower, upper = scenario.robot.lower_rad, scenario.robot.upper_rad
    names = ["network", "exact check of D(z, c)", "after 1 Newton step", "after 2 Newton steps", "after 3 Newton steps"]
    said: dict[str, list[bool]] = {n: [] for n in names}
    truth: list[bool] = []
    for s in range(len(scenes)):
        rows = slice(offsets[s], offsets[s + 1])
        z = torch.as_tensor(labels["z"][rows], dtype=torch.float32)
        c = torch.as_tensor(labels["c"][rows], dtype=torch.float32)
        with torch.no_grad():
            features = models.validity.encode(torch.as_tensor(scenes.occupancy[s][None], dtype=torch.float32))[0]
            said["network"] += list(models.validity.head_forward(features, z, c).numpy() > 0)
            decoded = models.cvae.decode(z, c).double().numpy()
        for q_hat, ci, valid in zip(decoded, labels["c"][rows], labels["valid"][rows]):
            cond = ci if scenario.condition_dim else scenario.constraint.default_condition
            checker = scenario.collision_checker(cond, scenes.boxes[s])
            said[names[1]].append(checker.is_valid(np.clip(q_hat, lower, upper)))
            for k in (1, 2, 3):
                q_k = project(scenario.constraint, q_hat, cond, max_iterations=k, validate=False).q
                said[names[1 + k]].append(checker.is_valid(np.clip(q_k, lower, upper)))
            truth.append(bool(valid))
    truth_arr = np.array(truth)
    print(f"{scenario_name}: {len(truth_arr)} labels of {len(scenes)} test scenes, {truth_arr.mean():.1%} valid")
    for name, values in said.items():
        v = np.array(values)
        print(f"  {name:24s} agrees with the label in {(v == truth_arr).mean():.1%}  (says valid: {v.mean():.1%})")


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) not in (3, 4):
        sys.exit(__doc__)
    main(args[0], Path(args[1]), Path(args[2]), int(args[3]) if len(args) == 4 else 20)

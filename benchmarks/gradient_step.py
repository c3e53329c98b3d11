"""The distance network's gradient-step metric on more samples than the model card's.

The card's metric (``training.evaluate.evaluate_distance``) steps 10 colliding labels per test
scene (about 1,000 in all, a 95 % interval of about +-2.8 points). This script also steps every
colliding label (about 10,000) and prints both with binomial intervals.

Usage: python benchmarks/gradient_step.py SCENARIO DATA_DIR   (the shipped models of SCENARIO)
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario
from lpo_planner.training.evaluate import evaluate_distance
from lpo_planner.training.scene_data import load_scene_set

MODELS = Path(__file__).resolve().parents[1] / "models"


def main(name: str, data_dir: Path) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(name)
    models = load_models(MODELS / name, scenario)
    scenes = load_scene_set(data_dir, "test")
    for per_scene in (10, 100):
        r = evaluate_distance(scenario, models.cvae, models.distance, scenes, grad_samples_per_scene=per_scene)
        p, n = r["gradient_step_improves"], r["gradient_step_samples"]
        half = 1.96 * (p * (1 - p) / n) ** 0.5
        print(f"{name}, up to {per_scene} colliding labels per scene: one step raises the true d_min in {p:.1%} of "
              f"{n} (95 % interval {p - half:.1%}-{p + half:.1%})", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]))

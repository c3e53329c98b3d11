"""A validity network's accuracy on training scenes against held-out ones (does it under- or over-fit?).

Usage:
    python benchmarks/validity_labels/fit_gap.py SCENARIO MODELS_DIR DATA_DIR [N_TRAIN_SCENES]
scores MODELS_DIR's validity network on the cached labels (``validity_{train,test}.npz``, which
must be those of MODELS_DIR's CVAE) of the first N_TRAIN_SCENES (default 200) training scenes
and of the 100 test scenes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.networks.bundle import load_network
from lpo_planner.scenarios import load_scenario
from lpo_planner.training.evaluate import evaluate_validity
from lpo_planner.training.pipeline import _samples
from lpo_planner.training.scene_data import load_scene_set
from lpo_planner.training.scene_nets import predict


def main(name: str, models_dir: Path, data_dir: Path, n_train: int) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(name)
    net = load_network(models_dir, "validity", scenario)
    net.attach_cvae(load_network(models_dir, "cvae", scenario))
    if net.newton_steps:
        net.attach_constraint(scenario.constraint)
    for split, n in (("train", n_train), ("test", 100)):
        labels = np.load(data_dir / f"validity_{split}.npz")
        offsets = np.concatenate([[0], np.cumsum(labels["counts"])])[:n + 1]
        rows = [(labels["z"][a:b], labels["c"][a:b], labels["valid"][a:b]) for a, b in zip(offsets[:-1], offsets[1:])]
        logits = torch.cat(predict(net, _samples(load_scene_set(data_dir, split, n).occupancy, rows))).numpy()
        m = evaluate_validity(logits, np.concatenate([r[2] for r in rows]) > 0.5)
        print(f"{name} {split}: {n} scenes, {m['n_samples']} labels; accuracy {m['accuracy']:.1%}, AUROC {m['auroc']:.3f}, "
              f"false valid {m['false_valid_rate']:.1%}")


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 3:
        sys.exit(__doc__)
    main(a[0], Path(a[1]), Path(a[2]), int(a[3]) if len(a) > 3 else 200)

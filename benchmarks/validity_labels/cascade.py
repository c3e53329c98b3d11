"""A cascade: the shipped validity head decides where it is confident, the explicit-geometry MLP
of ``clearance_features.py`` elsewhere. How much must be routed to the MLP for 90 %?

Scores the cascade on the data folder's 20,000 cached held-out labels, for bands of the shipped
head's probability (inside the band: routed to the MLP).

Usage:
    python benchmarks/validity_labels/cascade.py SCENARIO MODELS_DIR DATA_DIR MLP.pt
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario
from lpo_planner.sdf import SignedDistanceField
from lpo_planner.training.scene_data import load_scene_set
from lpo_planner.training.scene_nets import SceneSamples, predict

from clearance_features import features, iterates  # this folder's scripts
from clearance_planning import load_mlp


def main(name: str, models_dir: Path, data: Path, pt: Path) -> None:
    torch.set_num_threads(2)
    sc = load_scenario(name)
    models = load_models(models_dir, sc)
    cvae = models.cvae
    lab = np.load(data / "validity_test.npz")
    scenes = load_scene_set(data, "test")
    offs = np.concatenate([[0], np.cumsum(lab["counts"])])
    cuts = list(zip(offs[:-1], offs[1:]))
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)
    ss = SceneSamples(f(scenes.occupancy), [f(lab["z"][i:j]) for i, j in cuts], [f(lab["c"][i:j]) for i, j in cuts],
                      [f(lab["valid"][i:j]) for i, j in cuts], None)
    cheap = torch.cat(predict(models.validity, ss)).numpy()
    q = iterates(sc, cvae, lab["z"], lab["c"], 3)
    x = np.concatenate([features(sc, cvae, q[i:j], lab["c"][i:j], SignedDistanceField(scenes.sdf_m[n].astype(np.float64), sc.grid))
                        for n, (i, j) in enumerate(cuts)])
    net, mean, std, _ = load_mlp(pt)
    with torch.no_grad():
        acc_logit = net(torch.as_tensor((x - mean) / std, dtype=torch.float32))[:, 0].numpy()
    y = lab["valid"] > 0.5
    print(f"{name}: shipped head {((cheap > 0) == y).mean():.1%}, MLP {((acc_logit > 0) == y).mean():.1%}")
    p = 1 / (1 + np.exp(-cheap))
    for band in (0.02, 0.05, 0.1, 0.2, 0.3, 0.4):
        route = (p > band) & (p < 1 - band)
        pred = np.where(route, acc_logit > 0, cheap > 0)
        print(f"band {band:.2f}-{1-band:.2f}: routed {route.mean():.1%}, cascade accuracy {(pred == y).mean():.1%}, "
              f"false valid {pred[~y].mean():.1%}")


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) != 4:
        sys.exit(__doc__)
    main(a[0], Path(a[1]), Path(a[2]), Path(a[3]))

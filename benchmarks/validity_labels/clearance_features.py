"""Validity from explicit geometry: the envelope clearance of a Newton iterate in the scene's SDF.

The learned heads stall below 90 % on the dual arm (README here). Two gaps remain: where the
projection ends, and whether the robot there collides with the scene. This script closes the
second by hand: it feeds an MLP the configuration after K Newton steps from D(z, c) (K = -1: the
cached proj(D(z, c)) itself, an upper bound), its joint-frame poses, and the clearance of each
envelope sphere (robot and tray) in the scene's 32^3 SDF (SDF at the centre - radius, metres,
clipped to [-0.1, 0.3]), and prints the held-out accuracy.

Usage:
    python benchmarks/validity_labels/clearance_features.py SCENARIO MODELS_DIR DATA_DIR K [STEPS] [SAVE.pt|-] [HIDDEN]
(SAVE.pt: the trained MLP, for ``clearance_planning.py``)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import newton_iterates
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario
from lpo_planner.sdf import SignedDistanceField
from lpo_planner.training.evaluate import evaluate_validity
from lpo_planner.training.scene_data import load_scene_set

from link_features import fit, joint_poses  # this folder's script


def features(scenario, cvae, q: np.ndarray, c: np.ndarray, field: SignedDistanceField) -> np.ndarray:
    """One scene's inputs (n, F) for configurations q (n, nq), radians, conditions c (n, l):
    scaled q and c, joint-frame poses, and 10 x each envelope sphere's clearance (metres,
    clipped to [-0.1, 0.3])."""
    with torch.no_grad():
        centres, radii = scenario.envelope_torch(torch.as_tensor(q), c)
        qn = cvae.q_norm(torch.as_tensor(q, dtype=torch.float32)).numpy()
        cn = cvae.condition(torch.as_tensor(c, dtype=torch.float32)).numpy()
    clr = field.interpolate(centres.numpy().reshape(-1, 3)).reshape(radii.shape) - radii.numpy()
    return np.concatenate([qn, cn, joint_poses(scenario.robot, q), 10.0 * clr.clip(-0.1, 0.3)], 1).astype(np.float32)


def iterates(scenario, cvae, z: np.ndarray, c: np.ndarray, k: int) -> np.ndarray:
    """The configurations after k Newton steps from D(z, c), (n, nq), radians."""
    with torch.no_grad():
        q = cvae.decode(torch.as_tensor(z, dtype=torch.float32), torch.as_tensor(c, dtype=torch.float32)).double().numpy()
    return newton_iterates(scenario.constraint, q, c, k) if k else q


def main(name: str, models_dir: Path, data_dir: Path, k: int, steps: int, save: Path | None,
         hidden: tuple[int, ...]) -> None:
    torch.set_num_threads(2)
    scenario = load_scenario(name)
    cvae = load_models(models_dir, scenario).cvae
    feats, ys = {}, {}
    for s in ("train", "test"):
        t0 = time.perf_counter()
        lab = np.load(data_dir / f"validity_{s}.npz")
        scenes = load_scene_set(data_dir, s)
        q = (np.load(data_dir / f"projections_{s}.npz")["q_proj"] if k < 0
             else iterates(scenario, cvae, lab["z"], lab["c"], k))
        offs = np.concatenate([[0], np.cumsum(lab["counts"])])
        feats[s] = np.concatenate([features(scenario, cvae, q[i:j], lab["c"][i:j],
                                            SignedDistanceField(scenes.sdf_m[n].astype(np.float64), scenario.grid))
                                   for n, (i, j) in enumerate(zip(offs[:-1], offs[1:]))])
        ys[s] = lab["valid"]
        print(f"{s}: {len(q)} samples, {feats[s].shape[1]} features, {time.perf_counter() - t0:.0f} s", flush=True)
    print(f"{name} K={k} hidden {list(hidden)}:", end=" ")
    net, mean, std = fit("clearance", feats, ys, steps, hidden)
    with torch.no_grad():
        logits = net(torch.as_tensor((feats["test"] - mean) / std, dtype=torch.float32))[:, 0].numpy()
    m = evaluate_validity(logits, ys["test"] > 0.5)
    print(f"held out: accuracy {m['accuracy']:.1%}, AUROC {m['auroc']:.3f}, false valid {m['false_valid_rate']:.1%}")
    if save is not None:
        torch.save({"state": net.state_dict(), "mean": mean, "std": std, "k": k}, save)


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 4:
        sys.exit(__doc__)
    main(a[0], Path(a[1]), Path(a[2]), int(a[3]), int(a[4]) if len(a) > 4 else 8000, Path(a[5]) if len(a) > 5 and a[5] != "-" else None,
         tuple(int(h) for h in a[6].split(",")) if len(a) > 6 else (512, 512, 512))

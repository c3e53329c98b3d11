"""Does a classifier of the scene-independent validity need link poses rather than joint angles?

The validity head sees configurations as joint angles. Self and fixed-object collision, most of
the invalid dual-arm labels, is a function of where the links are, which the angles give only
through 14 chained rotations. This script trains one MLP per input on the intrinsic labels of a
data folder's cached validity labels (``intrinsic.py cached`` and ``projection_targets.py``
first) and prints the held-out accuracy of each:

* ``angles(proj)``: the projected configuration proj(D(z, c)) the label describes, scaled joint
  angles (n, nq);
* ``poses(proj)``: the world poses of every joint frame at proj(D(z, c)) (translation in metres
  and rotation matrix, (n, 12 nq));
* ``angles(D)``, ``poses(D)``: the same at the raw decode D(z, c), with z and c, which is what a
  head can be given without projecting.

Usage:
    python benchmarks/validity_labels/link_features.py SCENARIO DATA_DIR [STEPS] [HIDDEN] [FRACTION] [INPUTS]
FRACTION (default 1) trains on the labels of that share of the training scenes (a learning
curve); INPUTS is a comma-separated subset of the four inputs above (default all).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import torch
from torch import nn

from lpo_planner.scenarios import load_scenario


INPUTS = ("angles(proj)", "poses(proj)", "angles(D)", "poses(D)")


def joint_poses(robot, q: np.ndarray) -> np.ndarray:
    """Translations (m) and rotation matrices of every joint frame, shape (n, 12 nq)."""
    model, data = robot.model, robot.model.createData()
    out = np.empty((len(q), 12 * (model.njoints - 1)), np.float32)
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        out[k] = np.concatenate([np.concatenate([m.translation, m.rotation.ravel()]) for m in data.oMi[1:]])
    return out


def fit(name: str, x: dict, y: dict, steps: int, hidden: tuple[int, ...]) -> tuple[nn.Module, np.ndarray, np.ndarray]:
    """Train an MLP classifier on x["train"] -> y["train"]; print held-out accuracy. Returns the
    network (logits of standardised inputs) and the inputs' mean and std."""
    torch.manual_seed(0)
    mean, std = x["train"].mean(0), x["train"].std(0) + 1e-6
    xs = {k: torch.as_tensor((v - mean) / std, dtype=torch.float32) for k, v in x.items()}
    ys = {k: torch.as_tensor(v.astype(np.float32)) for k, v in y.items()}
    layers, width = [], xs["train"].shape[1]
    for h in hidden:
        layers += [nn.Linear(width, h), nn.LeakyReLU()]
        width = h
    net = nn.Sequential(*layers, nn.Linear(width, 1))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen, t0 = torch.Generator().manual_seed(0), time.perf_counter()
    for _ in range(steps):
        idx = torch.randint(0, len(ys["train"]), (1024,), generator=gen)
        loss = nn.functional.binary_cross_entropy_with_logits(net(xs["train"][idx])[:, 0], ys["train"][idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    with torch.no_grad():
        acc = {k: float(((net(xs[k])[:, 0] > 0) == (ys[k] > 0.5)).float().mean()) for k in xs}
    print(f"{name:14s} inputs {xs['train'].shape[1]:4d}: train {acc['train']:.1%}, held out {acc['test']:.1%} "
          f"(majority {max(y['test'].mean(), 1 - y['test'].mean()):.1%}); {time.perf_counter() - t0:.0f} s", flush=True)
    return net, mean, std


def main(scenario_name: str, data_dir: Path, steps: int, hidden: tuple[int, ...], fraction: float,
         inputs: set[str]) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(scenario_name)
    robot = scenario.robot
    splits = ("train", "test")
    labels = {s: np.load(data_dir / f"validity_{s}.npz") for s in splits}
    proj = {s: np.load(data_dir / f"projections_{s}.npz") for s in splits}
    intrinsic = {s: np.load(data_dir / f"intrinsic_{s}.npy") for s in splits}
    if fraction < 1:  # the first share of the training scenes, whole
        n = int(np.sum(labels["train"]["counts"][:int(round(fraction * len(labels["train"]["counts"])))]))
        labels["train"] = {k: labels["train"][k][:n] for k in ("z", "c", "valid")}
        proj["train"] = {k: proj["train"][k][:n] for k in ("q_hat", "q_proj", "converged")}
        intrinsic["train"] = intrinsic["train"][:n]
    scale = lambda q: (q - robot.lower_rad) / (robot.upper_rad - robot.lower_rad)
    # on the projected configuration: only the converged, in-limit labels (the rest are invalid by rule)
    keep = {s: proj[s]["converged"] & np.all((proj[s]["q_proj"] >= robot.lower_rad)
                                             & (proj[s]["q_proj"] <= robot.upper_rad), 1) for s in splits}
    y = {s: intrinsic[s][keep[s]] for s in splits}
    print(f"{scenario_name}: {keep['train'].sum()} / {keep['test'].sum()} converged in-limit labels, "
          f"intrinsically valid {y['test'].mean():.1%} of the held-out ones", flush=True)
    if "angles(proj)" in inputs:
        fit("angles(proj)", {s: scale(proj[s]["q_proj"][keep[s]]) for s in splits}, y, steps, hidden)
    if "poses(proj)" in inputs:
        fit("poses(proj)", {s: joint_poses(robot, proj[s]["q_proj"][keep[s]]) for s in splits}, y, steps, hidden)
    # on the raw decode, every label: what a head can be given without projecting
    y = {s: intrinsic[s] for s in splits}
    zc = {s: np.concatenate([labels[s]["z"], labels[s]["c"].reshape(len(labels[s]["z"]), -1)], 1) for s in splits}
    if "angles(D)" in inputs:
        fit("angles(D)", {s: np.concatenate([zc[s], scale(proj[s]["q_hat"])], 1) for s in splits}, y, steps, hidden)
    if "poses(D)" in inputs:
        fit("poses(D)", {s: np.concatenate([zc[s], joint_poses(robot, proj[s]["q_hat"])], 1) for s in splits}, y,
            steps, hidden)


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 2:
        sys.exit(__doc__)
    main(a[0], Path(a[1]), int(a[2]) if len(a) > 2 else 10000,
         tuple(int(h) for h in a[3].split(",")) if len(a) > 3 else (512, 512, 512),
         float(a[4]) if len(a) > 4 else 1.0, set(a[5].split(",")) if len(a) > 5 else set(INPUTS))

"""Validity heads given more of the projection: how far can the input alone take accuracy?

Trains the shipped validity architecture (conv encoder, FEATURES voxel features, hidden layers
HIDDEN, D(z, c) input, 12,000 steps with early stopping) on a data folder's cached labels, with
one more input per sample, and prints the held-out metrics:

* ``newton K``: the iterate after K Newton steps from D(z, c) (what ``--validity-newton-steps``
  ships, K = 0 for none);
* ``projected``: proj(D(z, c)) itself, the configuration the label describes (an upper bound
  for any input derived from z; needs ``projection_targets.py`` first);
* ``learned``: an MLP's estimate of proj(D(z, c)) from (D(z, c), c), trained first on the
  same projections.

Usage:
    python benchmarks/validity_labels/head_inputs.py SCENARIO MODELS_DIR DATA_DIR INPUT [K] [FEATURES] [HIDDEN]
e.g. ... panda_dual models/panda_dual data/panda_dual projected 0 4 512,512,512
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from lpo_planner.constraints import newton_iterates
from lpo_planner.networks.bundle import load_models
from lpo_planner.networks.scene_nets import ValidityNet
from lpo_planner.scenarios import load_scenario
from lpo_planner.training.evaluate import evaluate_validity
from lpo_planner.training.scene_data import load_scene_set
from lpo_planner.training.scene_nets import (SceneNetConfig, SceneSamples, predict, train_scene_net, validity_loss,
                                             validity_val_metric)


def learned_projection(cvae, q_hat: dict, q_proj: dict, c: dict, steps: int = 12000, width: int = 512) -> dict:
    """Fit q_norm(proj) - q_norm(D) from (q_norm(D), scaled c); return its estimates per split."""
    with torch.no_grad():
        x = {k: torch.cat([cvae.q_norm(torch.as_tensor(q_hat[k], dtype=torch.float32)),
                           cvae.condition(torch.as_tensor(c[k], dtype=torch.float32))], 1) for k in q_hat}
        y = cvae.q_norm(torch.as_tensor(q_proj["train"], dtype=torch.float32)) - x["train"][:, :cvae.nq]
    net = nn.Sequential(nn.Linear(x["train"].shape[1], width), nn.LeakyReLU(), nn.Linear(width, width), nn.LeakyReLU(),
                        nn.Linear(width, width), nn.LeakyReLU(), nn.Linear(width, cvae.nq))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(0)
    for _ in range(steps):
        idx = torch.randint(0, len(y), (1024,), generator=gen)
        loss = ((net(x["train"][idx]) - y[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    with torch.no_grad():
        est = {k: cvae.q_norm.inverse(x[k][:, :cvae.nq] + net(x[k])).double().numpy() for k in x}
    rms = lambda a, b: float(np.sqrt(np.mean((a - b) ** 2)))
    print(f"learned projection: held-out RMS to proj(D) {rms(est['test'], q_proj['test']):.3f} rad "
          f"(D itself: {rms(q_hat['test'], q_proj['test']):.3f})")
    return est


def main(name: str, models_dir: Path, data_dir: Path, kind: str, k: int, features: int, hidden: tuple[int, ...]) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(name)
    models = load_models(models_dir, scenario)
    cvae = models.cvae
    scenes = {s: load_scene_set(data_dir, s) for s in ("train", "test")}
    labels = {s: np.load(data_dir / f"validity_{s}.npz") for s in scenes}
    c = {s: labels[s]["c"] for s in scenes}
    if kind == "newton":
        with torch.no_grad():
            q_hat = {s: cvae.decode(torch.as_tensor(labels[s]["z"], dtype=torch.float32),
                                    torch.as_tensor(c[s], dtype=torch.float32)).double().numpy() for s in scenes}
        extra = {s: newton_iterates(scenario.constraint, q_hat[s], c[s], k) if k else None for s in scenes}
    else:
        proj = {s: np.load(data_dir / f"projections_{s}.npz") for s in scenes}
        q_proj = {s: proj[s]["q_proj"] for s in scenes}
        extra = q_proj if kind == "projected" else learned_projection(
            cvae, {s: proj[s]["q_hat"] for s in scenes}, q_proj, c)
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)

    def samples(s: str) -> SceneSamples:
        offs = np.concatenate([[0], np.cumsum(labels[s]["counts"])])
        cuts = list(zip(offs[:-1], offs[1:]))
        cut = lambda a: [f(a[i:j]) for i, j in cuts]
        return SceneSamples(f(scenes[s].occupancy), cut(labels[s]["z"]), cut(c[s]), cut(labels[s]["valid"]),
                            cut(extra[s]) if extra[s] is not None else None)

    con = scenario.constraint
    net = ValidityNet(cvae.latent_dim, scenario.condition_dim, con.condition_lower, con.condition_upper,
                      features=features, hidden=hidden, decoded_input=scenario.robot.nq,
                      newton_steps=1 if extra["train"] is not None else 0)  # 1: the head takes one more nq input
    net.attach_cvae(cvae)
    cfg = SceneNetConfig(features=features, hidden=hidden, steps=12000)
    t0 = time.perf_counter()
    res = train_scene_net(net, samples("train"), validity_loss, validity_val_metric, cfg, "validity", progress=False)
    test = samples("test")
    metrics = evaluate_validity(torch.cat(predict(res.net, test)).numpy(), torch.cat(test.y).numpy() > 0.5)
    print(f"{name} {kind} {k if kind == 'newton' else ''} features {features} hidden {list(hidden)}: {res.steps} steps, "
          f"{time.perf_counter() - t0:.0f} s; accuracy {metrics['accuracy']:.1%}, AUROC {metrics['auroc']:.3f}, "
          f"false valid {metrics['false_valid_rate']:.1%}")


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 4 or a[3] not in ("newton", "projected", "learned"):
        sys.exit(__doc__)
    main(a[0], Path(a[1]), Path(a[2]), a[3], int(a[4]) if len(a) > 4 else 0, int(a[5]) if len(a) > 5 else 4,
         tuple(int(h) for h in a[6].split(",")) if len(a) > 6 else (256, 256, 256))

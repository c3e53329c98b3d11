"""The scene-independent part of a validity label: could a separate network learn it well?

A label is invalid when the projection of D(z, c) fails, leaves the joint limits, collides with
the robot itself or the fixed objects (all "intrinsic": no scene changes them), or collides with
the scene's random boxes. Intrinsic labels need no scene, so they can be drawn by the million.
This script measures whether a network trained on them alone, combined with a scene part,
could lift validity accuracy to the 90 % bar.

Subcommands (data folders as written by ``lpo-planner generate`` and ``train``):
    causes SCENARIO MODELS_DIR DATA_DIR N_SCENES
        causes of the invalid test labels; the shipped network's accuracy per cause
        (needs ``projection_targets.py`` first, for ``projections_test.npz``)
    cached SCENARIO DATA_DIR SPLIT
        intrinsic labels of the cached labels -> DATA_DIR/intrinsic_SPLIT.npy
    prior SCENARIO MODELS_DIR N OUT.npz
        N prior samples z ~ N(0, I), c ~ U (10 per condition) with intrinsic labels
    net SCENARIO MODELS_DIR PRIOR.npz DATA_DIR [HIDDEN] [EPOCHS]
        an MLP on (z, c, D(z, c)) trained on PRIOR.npz (its first 20,000 held out), scored on the
        test labels' intrinsic part and, combined with an exact scene check, on the labels
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import Scenario, load_scenario
from lpo_planner.training.scene_data import load_scene_set

_WORKER: dict = {}


def _condition(scenario: Scenario, c: np.ndarray) -> np.ndarray:
    return c if scenario.condition_dim else scenario.constraint.default_condition


def intrinsic_valid(scenario: Scenario, checker, q: np.ndarray, converged: bool) -> bool:
    """Converged, within the limits, free of self and fixed-object collision (``checker``: no boxes)."""
    robot = scenario.robot
    return bool(converged and np.all(q >= robot.lower_rad) and np.all(q <= robot.upper_rad) and checker.is_valid(q))


def _init(name: str, models_dir: str | None) -> None:
    torch.set_num_threads(1)
    _WORKER["scenario"] = scenario = load_scenario(name)
    if models_dir is not None:
        _WORKER["cvae"] = load_models(Path(models_dir), scenario).cvae.eval()


def _cached_job(args) -> np.ndarray:
    conditions, q_proj, converged = args
    scenario, out, last, checker = _WORKER["scenario"], [], None, None
    for c, q, ok in zip(conditions, q_proj, converged):
        cond = _condition(scenario, c)
        if last is None or not np.array_equal(cond, last):
            checker, last = scenario.collision_checker(cond, ()), cond
        out.append(intrinsic_valid(scenario, checker, q, ok))
    return np.array(out, dtype=bool)


def _prior_job(args) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    seed, n, per_condition = args
    scenario, cvae = _WORKER["scenario"], _WORKER["cvae"]
    rng = np.random.default_rng([seed, 4242])
    zs, cs, ys = [], [], []
    for _ in range(n // per_condition):
        c = (rng.uniform(scenario.constraint.condition_lower, scenario.constraint.condition_upper)
             if scenario.condition_dim else scenario.constraint.default_condition)
        checker = scenario.collision_checker(c, ())
        z = rng.standard_normal((per_condition, cvae.latent_dim))
        with torch.no_grad():
            q_hat = cvae.decode(torch.as_tensor(z, dtype=torch.float32),
                                torch.as_tensor(np.tile(c, (per_condition, 1)), dtype=torch.float32)).double().numpy()
        for zi, qi in zip(z, q_hat):
            res = project(scenario.constraint, qi, c, validate=False)
            zs.append(zi)
            cs.append(c)
            ys.append(intrinsic_valid(scenario, checker, res.q, res.converged))
    return np.array(zs, np.float32), np.array(cs, np.float32).reshape(len(zs), -1), np.array(ys, dtype=bool)


def causes(name: str, models_dir: Path, data_dir: Path, n_scenes: int) -> None:
    torch.set_num_threads(1)
    scenario = load_scenario(name)
    models = load_models(models_dir, scenario)
    scenes = load_scene_set(data_dir, "test", n_scenes)
    labels, proj = np.load(data_dir / "validity_test.npz"), np.load(data_dir / "projections_test.npz")
    offsets = np.concatenate([[0], np.cumsum(labels["counts"])])
    rows = []
    for s in range(n_scenes):
        sel = slice(offsets[s], offsets[s + 1])
        with torch.no_grad():
            features = models.validity.encode(torch.as_tensor(scenes.occupancy[s][None], dtype=torch.float32))[0]
            net = models.validity.head_forward(features, torch.as_tensor(labels["z"][sel], dtype=torch.float32),
                                               torch.as_tensor(labels["c"][sel], dtype=torch.float32)).numpy() > 0
        for c, valid, q, converged, said in zip(labels["c"][sel], labels["valid"][sel], proj["q_proj"][sel],
                                                proj["converged"][sel], net):
            cond = _condition(scenario, c)
            in_limits = bool(np.all(q >= scenario.robot.lower_rad) and np.all(q <= scenario.robot.upper_rad))
            intrinsic = intrinsic_valid(scenario, scenario.collision_checker(cond, ()), q, converged)
            rows.append((valid, converged, in_limits, intrinsic, said))
    valid, converged, in_limits, intrinsic, said = np.array(rows).T
    bad = ~valid
    print(f"{name}: {len(valid)} labels of {n_scenes} test scenes; intrinsically valid {intrinsic.mean():.1%}")
    print(f"  invalid labels: projection failed {np.mean(~converged[bad]):.1%}, out of limits "
          f"{np.mean(converged[bad] & ~in_limits[bad]):.1%}, self or fixed-object collision "
          f"{np.mean(converged[bad] & in_limits[bad] & ~intrinsic[bad]):.1%}, scene boxes only {np.mean(intrinsic[bad]):.1%}")
    print(f"  shipped network: accuracy {np.mean(said == valid):.1%}; right on valid labels {np.mean(said[valid]):.1%}, "
          f"on intrinsically invalid {np.mean(~said[~intrinsic]):.1%}, on scene-only invalid {np.mean(~said[intrinsic & bad]):.1%}")
    print(f"  an exact intrinsic check AND the shipped network: {np.mean((intrinsic & said) == valid):.1%}")


def cached(name: str, data_dir: Path, split: str) -> None:
    labels, proj = np.load(data_dir / f"validity_{split}.npz"), np.load(data_dir / f"projections_{split}.npz")
    n, step, start = len(labels["valid"]), 5000, time.perf_counter()
    jobs = [(labels["c"][i:i + step], proj["q_proj"][i:i + step], proj["converged"][i:i + step]) for i in range(0, n, step)]
    with mp.get_context("spawn").Pool(2, initializer=_init, initargs=(name, None)) as pool:
        intrinsic = np.concatenate(pool.map(_cached_job, jobs, chunksize=1))
    np.save(data_dir / f"intrinsic_{split}.npy", intrinsic)
    print(f"{name} {split}: {n} labels, intrinsically valid {intrinsic.mean():.1%} "
          f"(of the valid labels {intrinsic[labels['valid']].mean():.1%}); {time.perf_counter() - start:.0f} s")


def prior(name: str, models_dir: Path, n: int, out: Path) -> None:
    chunk, start = 2000, time.perf_counter()
    with mp.get_context("spawn").Pool(2, initializer=_init, initargs=(name, str(models_dir))) as pool:
        parts = pool.map(_prior_job, [(s, chunk, 10) for s in range(n // chunk)], chunksize=1)
    z, c, valid = (np.concatenate([p[i] for p in parts]) for i in range(3))
    np.savez(out, z=z, c=c, valid=valid)
    print(f"{name}: {len(valid)} prior samples, intrinsically valid {valid.mean():.1%}; {time.perf_counter() - start:.0f} s")


def _inputs(cvae, z: np.ndarray, c: np.ndarray) -> torch.Tensor:
    """[z, scaled c, scaled D(z, c)] (n, dz + l + nq), as the validity head sees them, in chunks."""
    out = []
    for i in range(0, len(z), 50000):
        zi, ci = torch.as_tensor(z[i:i + 50000], dtype=torch.float32), torch.as_tensor(c[i:i + 50000], dtype=torch.float32)
        with torch.no_grad():
            out.append(torch.cat([zi, cvae.condition(ci), cvae.q_norm(cvae.decode(zi, ci))], 1))
    return torch.cat(out)


def net(name: str, models_dir: Path, prior_file: Path, data_dir: Path, hidden: list[int], epochs: int) -> None:
    torch.manual_seed(0)
    torch.set_num_threads(2)
    scenario = load_scenario(name)
    cvae = load_models(models_dir, scenario).cvae.eval()
    samples = np.load(prior_file)
    x = _inputs(cvae, samples["z"], samples["c"])
    y = torch.as_tensor(samples["valid"].astype(np.float32))
    held = 20000
    labels = np.load(data_dir / "validity_test.npz")
    intrinsic = np.load(data_dir / "intrinsic_test.npy")
    x_test = _inputs(cvae, labels["z"], labels["c"])
    layers: list[nn.Module] = []
    width = x.shape[1]
    for h in hidden:
        layers += [nn.Linear(width, h), nn.LeakyReLU()]
        width = h
    model = nn.Sequential(*layers, nn.Linear(width, 1))
    optimizer = torch.optim.Adam(model.parameters(), 1e-3)
    per_epoch = (len(x) - held) // 1024
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, epochs * per_epoch)
    loss_fn, start = nn.BCEWithLogitsLoss(), time.perf_counter()
    for epoch in range(epochs):
        model.train()
        order = held + torch.randperm(len(x) - held)
        for b in range(per_epoch):
            idx = order[b * 1024:(b + 1) * 1024]
            loss = loss_fn(model(x[idx])[:, 0], y[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
        model.eval()
        with torch.no_grad():
            held_acc = ((model(x[:held])[:, 0] > 0) == (y[:held] > 0.5)).float().mean().item()
            said = (model(x_test)[:, 0] > 0).numpy()
        print(f"  epoch {epoch + 1}: held-out prior samples {held_acc:.1%}, test labels' intrinsic part "
              f"{np.mean(said == intrinsic):.1%}; {time.perf_counter() - start:.0f} s", flush=True)
    valid = labels["valid"]
    scene_free = valid | ~intrinsic  # an exact check of the scene boxes (true where only intrinsic causes remain)
    print(f"{name}, hidden {hidden}, {len(x) - held} training samples: on the test labels, the network alone "
          f"{np.mean(said == valid):.1%}; AND an exact scene check {np.mean((said & scene_free) == valid):.1%}")


if __name__ == "__main__":
    command, rest = sys.argv[1], sys.argv[2:]
    if command == "causes":
        causes(rest[0], Path(rest[1]), Path(rest[2]), int(rest[3]))
    elif command == "cached":
        cached(rest[0], Path(rest[1]), rest[2])
    elif command == "prior":
        prior(rest[0], Path(rest[1]), int(rest[2]), Path(rest[3]))
    elif command == "net":
        net(rest[0], Path(rest[1]), Path(rest[2]), Path(rest[3]),
            [int(h) for h in (rest[4] if len(rest) > 4 else "512,512,512").split(",")], int(rest[5]) if len(rest) > 5 else 8)
    else:
        raise SystemExit(f"unknown subcommand {command!r}: causes, cached, prior or net")

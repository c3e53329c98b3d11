"""proj(D(z, c)) for every cached validity label of a data folder (input of head_inputs.py).

Usage:
    python benchmarks/validity_labels/projection_targets.py SCENARIO MODELS_DIR DATA_DIR
writes DATA_DIR/projections_{train,test}.npz: q_hat (D(z, c)), q_proj (the projection's last
iterate, radians), converged. 2 worker processes; 400,000 `panda_dual` labels take ~85 s here.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario

_WORKER: dict = {}


def _init(name: str) -> None:
    torch.set_num_threads(1)
    _WORKER["scenario"] = load_scenario(name)


def _project_chunk(args) -> tuple[np.ndarray, np.ndarray]:
    q_hat, c = args
    scenario = _WORKER["scenario"]
    out, ok = np.empty_like(q_hat), np.zeros(len(q_hat), bool)
    for i, (q, ci) in enumerate(zip(q_hat, c)):
        r = project(scenario.constraint, q, ci if scenario.condition_dim else None, validate=False)
        out[i], ok[i] = r.q, r.converged
    return out, ok


def main(name: str, models_dir: Path, data_dir: Path) -> None:
    scenario = load_scenario(name)
    cvae = load_models(models_dir, scenario, require=("cvae",)).cvae
    for kind in ("train", "test"):
        labels = np.load(data_dir / f"validity_{kind}.npz")
        z, c = labels["z"], labels["c"]
        with torch.no_grad():
            q_hat = cvae.decode(torch.as_tensor(z, dtype=torch.float32), torch.as_tensor(c, dtype=torch.float32)).double().numpy()
        chunks = [(q_hat[i:i + 2000], c[i:i + 2000]) for i in range(0, len(q_hat), 2000)]
        t0 = time.perf_counter()
        with mp.get_context("spawn").Pool(2, initializer=_init, initargs=(name,)) as pool:
            parts = pool.map(_project_chunk, chunks)
        q_proj, ok = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        np.savez(data_dir / f"projections_{kind}.npz", q_hat=q_hat, q_proj=q_proj, converged=ok)
        print(f"{kind}: {len(q_proj)} labels, {ok.mean():.1%} converged, {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]))

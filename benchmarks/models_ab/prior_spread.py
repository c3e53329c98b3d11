"""prior_spread.py DATA_DIR MODEL_DIR...: how far apart a panda_dual CVAE's prior decodes of one condition lie, against the data.

The manifold set holds 10 configurations per condition. For the last 60 conditions of
DATA_DIR/manifold.npz: the per-joint std of their 10 configurations, averaged over joints and
conditions (radians), and the same for 10 decodes of z ~ N(0, I) (seed 0) per condition, each
projected (500 Newton steps, tolerance 1e-4; failed projections left out). A CVAE whose prior
decodes gather in a small part of the manifold has a much smaller figure than the data."""
import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_network
from lpo_planner.scenarios import load_scenario

if __name__ == "__main__":
    torch.set_num_threads(1)
    sc = load_scenario("panda_dual")
    f = np.load(Path(sys.argv[1]) / "manifold.npz")
    n, per = 60, int(f["samples_per_condition"])
    q = f["q"][-per * n:].reshape(n, per, -1)
    c = f["c"][-per * n:].reshape(n, per, -1)[:, 0]
    print(f"manifold set: {q.std(1).mean():.3f} rad")
    for folder in sys.argv[2:]:
        net = load_network(Path(folder), "cvae", sc)
        rng, stds = np.random.default_rng(0), []
        for cond in c:
            z = torch.as_tensor(rng.standard_normal((per, net.latent_dim)), dtype=torch.float32)
            with torch.no_grad():
                decodes = net.decode(z, torch.as_tensor(np.repeat(cond[None], per, 0), dtype=torch.float32)).double().numpy()
            results = (project(sc.constraint, x, cond, tolerance=1e-4, max_iterations=500, validate=False) for x in decodes)
            stds.append(np.std([r.q for r in results if r.converged], 0).mean())
        print(f"{folder}: {np.mean(stds):.3f} rad")

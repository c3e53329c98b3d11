"""step_length.py DATA_DIR LABEL=MODEL_DIR...: joint-space length of one latent extension step of panda_dual CVAEs.

ConstrainedExtendZ steps 0.1 in Phi(z) (normal-CDF) space. For 1,000 prior draws z (seed 0),
each with the condition of a random manifold sample of DATA_DIR/manifold.npz and a random unit
direction in Phi space: |D(z', c) - D(z, c)| for z' = Phi^-1(Phi(z) + 0.1 u) (radians,
median and 90th percentile), and the same between the projections of the two decodes (first
200 pairs whose projections converge). A CVAE whose step is short needs more extensions, and
grows larger trees, to cross the same distance."""
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.special import ndtri
from scipy.stats import norm

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_network
from lpo_planner.scenarios import load_scenario

STEP = 0.1

if __name__ == "__main__":
    torch.set_num_threads(1)
    scenario = load_scenario("panda_dual")
    con = scenario.constraint
    f = np.load(Path(sys.argv[1]) / "manifold.npz")
    q_m, c_m = f["q"], f["c"]
    for arg in sys.argv[2:]:
        label, folder = arg.split("=", 1)
        cvae = load_network(Path(folder), "cvae", scenario).eval()
        rng = np.random.default_rng(0)
        idx = rng.choice(len(q_m), 1000, replace=False)
        c = torch.as_tensor(c_m[idx], dtype=torch.float32)
        z = rng.standard_normal((1000, cvae.latent_dim))
        u = rng.standard_normal(z.shape)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        z2 = ndtri(np.clip(norm.cdf(z) + STEP * u, 1e-9, 1 - 1e-9))
        with torch.no_grad():
            a = cvae.decode(torch.as_tensor(z, dtype=torch.float32), c).double().numpy()
            b = cvae.decode(torch.as_tensor(z2, dtype=torch.float32), c).double().numpy()
        step = np.linalg.norm(b - a, axis=1)
        projected = []
        for i in range(len(a)):
            ra, rb = project(con, a[i], c_m[idx[i]], validate=False), project(con, b[i], c_m[idx[i]], validate=False)
            if ra.converged and rb.converged:
                projected.append(np.linalg.norm(rb.q - ra.q))
            if len(projected) == 200:
                break
        print(f"{label:12s} decodes: median {np.median(step):.3f} rad (90th {np.percentile(step, 90):.3f}); "
              f"projected: median {np.median(projected):.3f} rad (90th {np.percentile(projected, 90):.3f})", flush=True)

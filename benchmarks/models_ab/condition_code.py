"""condition_code.py SCENARIO DATA_DIR MODEL_DIR...: whether a CVAE's latent code also encodes the condition c.

On the last 500 conditions of DATA_DIR/manifold.npz (10 configurations each): per latent
direction, the variance of the posterior means within a condition (averaged over conditions)
and the variance of the per-condition means between conditions. A code independent of c has
within about 0.9 and between about 0.1 (sampling noise of a mean of 10) in every direction; a
direction with within near 0 and between near 1 is a function of c. The planner draws
z ~ N(0, I) for one c, so such a direction puts most draws where that condition's data are not
encoded. Then, for 60 conditions, the per-joint std (radians, averaged) of the raw decodes
D(z, c) of three sets of z: that condition's posterior means, prior draws, and posterior means
of 60 other conditions."""
import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.networks.bundle import load_network
from lpo_planner.scenarios import load_scenario

if __name__ == "__main__":
    torch.set_num_threads(1)
    sc = load_scenario(sys.argv[1])
    f = np.load(Path(sys.argv[2]) / "manifold.npz")
    per, n = int(f["samples_per_condition"]), 500
    q, c = f["q"][-per * n:], f["c"][-per * n:]
    cond = c.reshape(n, per, -1)[:60, 0]
    cond_rows = torch.as_tensor(np.repeat(cond, per, 0), dtype=torch.float32)
    for folder in sys.argv[3:]:
        net = load_network(Path(folder), "cvae", sc)
        with torch.no_grad():
            mu, _ = net.encode(torch.as_tensor(q, dtype=torch.float32), torch.as_tensor(c, dtype=torch.float32))
            mu = mu.numpy().reshape(n, per, -1)
            spread = lambda z: net.decode(torch.as_tensor(z, dtype=torch.float32), cond_rows).numpy().reshape(60, per, -1).std(1).mean()
            own = spread(mu[:60].reshape(-1, mu.shape[-1]))
            prior = spread(np.random.default_rng(0).standard_normal((60 * per, mu.shape[-1])))
            other = spread(mu[100:160].reshape(-1, mu.shape[-1]))
        print(f"{folder}: latent {mu.shape[-1]}")
        print("  within-condition variance ", np.array2string(mu.var(1).mean(0), precision=2, max_line_width=200))
        print("  between-condition variance", np.array2string(mu.mean(1).var(0), precision=2, max_line_width=200))
        print(f"  raw decode spread per condition: own posterior means {own:.3f} rad, prior draws {prior:.3f}, other conditions' means {other:.3f}")

"""decode_clearance.py SCENARIO MODELS_DIR DATA_DIR [SCENES]: how well the clearance formula itself predicts the distance labels from z.

For each held-out distance label (q, c, d_min(q)) of the first SCENES test scenes (default
100): z = mu_E(q, c); the envelope clearance (the label's formula, metres) of the decode
D(z, c) and, on the first 30 scenes, of its projection proj(D(z, c)), against d_min(q); the
distance network's prediction; and blends w * network + (1 - w) * clearance(D(z, c)). The
clearance of the projected decode bounds what an exact geometric input computed from z
can tell; a blend that beats the network says the clearance carries information the
network lacks."""
import sys
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import project
from lpo_planner.networks.bundle import load_models
from lpo_planner.scenarios import load_scenario
from lpo_planner.sdf import SignedDistanceField
from lpo_planner.data.generate import envelope_min_distance
from lpo_planner.training.scene_data import load_scene_set

WEIGHTS = (0.25, 0.5, 0.75)

if __name__ == "__main__":
    torch.set_num_threads(1)
    scenario = load_scenario(sys.argv[1])
    models = load_models(Path(sys.argv[2]), scenario)
    scenes = load_scene_set(Path(sys.argv[3]), "test", limit=int(sys.argv[4]) if len(sys.argv) > 4 else None)
    con, cvae = scenario.constraint, models.cvae
    err_net, err_dec, sign_dec, err_proj, sign_proj, err_blend = [], [], [], [], [], []
    for s in range(len(scenes)):
        qs, cs, ds = scenes.label_q[s], scenes.label_c[s], scenes.label_d[s]
        sdf = SignedDistanceField(scenes.sdf_m[s].astype(np.float64), scenario.grid)
        ct = torch.as_tensor(cs, dtype=torch.float32)
        with torch.no_grad():
            z, _ = cvae.encode(torch.as_tensor(qs, dtype=torch.float32), ct)
            q_dec = cvae.decode(z, ct).double().numpy()
            feat = models.distance.encode(torch.as_tensor(scenes.sdf_m[s][None]))[0]
            pred = models.distance.head_forward(feat, z, ct, sdf=sdf).numpy()
        d_dec = envelope_min_distance(scenario, sdf, q_dec, cs.reshape(len(qs), -1))
        err_net.append(np.abs(pred - ds))
        err_dec.append(np.abs(d_dec - ds))
        sign_dec.append((d_dec < 0) == (ds < 0))
        err_blend.append(np.stack([np.abs(w * pred + (1 - w) * d_dec - ds) for w in WEIGHTS]))
        if s < 30:
            cond = [c if con.condition_dim else con.default_condition for c in cs]
            q_proj = np.stack([project(con, a, c, validate=False).q for a, c in zip(q_dec, cond)])
            d_proj = envelope_min_distance(scenario, sdf, q_proj, cs.reshape(len(qs), -1))
            err_proj.append(np.abs(d_proj - ds))
            sign_proj.append((d_proj < 0) == (ds < 0))
    cat = np.concatenate
    print(f"{scenario.name}, {sys.argv[2]}, {len(scenes)} test scenes, {len(cat(err_net))} labels")
    print(f"distance network: MAE {cat(err_net).mean() * 100:.2f} cm")
    print(f"clearance of D(z, c): MAE {cat(err_dec).mean() * 100:.2f} cm, sign {cat(sign_dec).mean() * 100:.1f} %")
    print(f"clearance of proj(D(z, c)) (first {len(err_proj)} scenes): MAE {cat(err_proj).mean() * 100:.2f} cm, "
          f"sign {cat(sign_proj).mean() * 100:.1f} %")
    blends = cat(err_blend, axis=1).mean(axis=1) * 100
    print("blends w * network + (1 - w) * clearance(D(z, c)): " + ", ".join(f"w = {w}: {b:.2f} cm" for w, b in zip(WEIGHTS, blends)))

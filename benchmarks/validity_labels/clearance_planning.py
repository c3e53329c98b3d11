"""Plan with a ``clearance_features.py`` validity MLP in place of the shipped validity head.

A prototype, not a shipped path: it replaces ``LatentModels.valid_probability`` by the MLP on
the K-step Newton iterate's features (scaled q and c, joint poses, per-sphere clearance in the
scene's SDF), and plans the problems paired against the shipped head (LCBiRRT-LPO, interval 5),
variant by variant on the same problem and seed. Prints the cost of one query and, per variant,
the mean run time on the runs both solved, split into validity queries and the rest.

Usage:
    python benchmarks/validity_labels/clearance_planning.py SCENARIO MLP.pt LIMIT_S SEEDS PROBLEMS...
e.g. ... panda_dual pd_k3.pt 5 0,1 $(seq 0 49)
"""

from __future__ import annotations

import collections
import sys
import time
from pathlib import Path

import numpy as np
import torch

from lpo_planner.constraints import newton_iterates
from lpo_planner.planning import latent_models
from lpo_planner.planning.factory import planner_for_problem
from lpo_planner.problems import load_problem, load_problem_set
from lpo_planner.scenarios import load_scenario
from lpo_planner.sphere_features import SphereFeatures

from clearance_features import features  # this folder's script

ACTIVE: list = []  # [(scenario, net, mean, std, k)] while the MLP variant plans
_init, _valid = latent_models.LatentModels.__init__, latent_models.LatentModels.valid_probability


def _patched_init(self, models, occupancy, sdf, condition, features_=None):
    _init(self, models, occupancy, sdf, condition, features_)
    self._sdf = sdf


class FastHead:
    """The MLP and its features in numpy for one scene and condition (``features``' layout;
    the geometry from ``sphere_features.SphereFeatures``)."""

    def __init__(self, scenario, cvae, net: torch.nn.Sequential, mean: np.ndarray, std: np.ndarray, k: int,
                 condition: np.ndarray, sdf) -> None:
        self.scenario, self.k, self.sdf = scenario, k, sdf
        self.c = np.asarray(condition, dtype=np.float64).reshape(1, -1)
        self.geometry = SphereFeatures(scenario, self.c[0])
        self.centre = cvae.q_norm.centre.numpy().astype(np.float64)
        self.half = cvae.q_norm.half_range.numpy().astype(np.float64)
        with torch.no_grad():
            self.cn = cvae.condition(torch.as_tensor(self.c, dtype=torch.float32)).numpy()[0]
        lin = [m for m in net if isinstance(m, torch.nn.Linear)]
        w = [m.weight.detach().double().numpy().T for m in lin]
        b = [m.bias.detach().double().numpy() for m in lin]
        # the input standardisation folded into the first layer; the condition's columns into its bias
        nq, nc = len(self.centre), len(self.cn)
        varies = std > 1e-4  # a constant column (a base joint's pose) standardises to 0
        w0 = np.where(varies[:, None], w[0] / std[:, None], 0.0)
        b[0] = b[0] - (np.where(varies, mean / std, 0.0)) @ w[0] + self.cn @ w0[nq:nq + nc]
        self.w_q, self.w_geo = w0[:nq].astype(np.float32), w0[nq + nc:].astype(np.float32)
        self.w = [x.astype(np.float32) for x in w[1:]]
        self.b = [x.astype(np.float32) for x in b]

    def logits(self, q: np.ndarray) -> np.ndarray:
        """q (n, nq) iterates, radians -> (n,) logits."""
        x = ((q - self.centre) / self.half).astype(np.float32) @ self.w_q + self.geometry(q, self.sdf) @ self.w_geo + self.b[0]
        for w, b in zip(self.w, self.b[1:]):
            x = np.maximum(x, np.float32(0.01) * x) @ w + b
        return x[:, 0]


SPENT = collections.Counter()  # validity query seconds, calls and rows in the current plan


def _patched_valid(self, z: np.ndarray) -> np.ndarray:
    t0 = time.perf_counter()
    try:
        return _query(self, z)
    finally:
        SPENT["s"] += time.perf_counter() - t0
        SPENT["calls"] += 1
        SPENT["rows"] += len(np.atleast_2d(z))


def _query(self, z: np.ndarray) -> np.ndarray:
    if not ACTIVE:
        return _valid(self, z)
    scenario, net, mean, std, k = ACTIVE[0]
    if getattr(self, "_fast", None) is None:
        self._fast = FastHead(scenario, self.cvae, net, mean, std, k, self.c.numpy()[0], self._sdf)
    q = self.decode(np.atleast_2d(z))
    if k:
        q = newton_iterates(scenario.constraint, q, self._fast.c[0], k)
    return 1.0 / (1.0 + np.exp(-self._fast.logits(q).astype(np.float64)))


def load_mlp(path: Path) -> tuple[torch.nn.Module, np.ndarray, np.ndarray, int]:
    """A ``clearance_features.py`` MLP (``link_features.fit``'s layout) and its input mean, std and K."""
    blob = torch.load(path, weights_only=False)
    shapes = [v.shape for key, v in blob["state"].items() if key.endswith("weight")]
    layers: list[torch.nn.Module] = []
    for out_dim, in_dim in shapes:
        layers += [torch.nn.Linear(in_dim, out_dim), torch.nn.LeakyReLU()]
    net = torch.nn.Sequential(*layers[:-1])
    net.load_state_dict(blob["state"])
    return net.eval(), blob["mean"], blob["std"], int(blob["k"])


def _seconds_per_query(bound, z: np.ndarray, repeats: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        bound.valid_probability(z)
    return (time.perf_counter() - t0) / repeats


def print_query_cost(bound, active: tuple) -> None:
    """One validity query of 1 and of 1,024 rows, the MLP against the shipped head, same bound scene."""
    z = np.random.default_rng(0).standard_normal((1024, bound.cvae.latent_dim))
    for rows, repeats in ((1, 20), (1024, 3)):
        ACTIVE[:] = [active]
        mlp = _seconds_per_query(bound, z[:rows], repeats)
        ACTIVE[:] = []
        shipped = _seconds_per_query(bound, z[:rows], repeats)
        print(f"query of {rows} rows: {mlp * 1e3:.2f} ms against {shipped * 1e3:.2f} ms (shipped head)")
    ACTIVE[:] = [active]


def main(name: str, mlp: Path, limit: float, seeds: list[int], problems: list[int]) -> None:
    torch.set_num_threads(1)
    latent_models.LatentModels.__init__ = _patched_init
    latent_models.LatentModels.valid_probability = _patched_valid
    scenario = load_scenario(name)
    net, mean, std, k = load_mlp(mlp)
    pset = load_problem_set(name)
    res, replans, spent = collections.defaultdict(list), collections.defaultdict(list), collections.defaultdict(list)
    for n in problems:
        pr = load_problem(scenario, n, pset)
        for s in seeds:
            row = []
            for label in ("shipped", "clearance"):
                ACTIVE[:] = [(scenario, net, mean, std, k)] if label == "clearance" else []
                pl = planner_for_problem("lcbirrt_lpo", scenario, pr, None, interval=5)
                SPENT.clear()
                r = pl.plan(pr.start, pr.goal, pr.condition, time_limit_s=limit, seed=s)
                res[label].append((r.success, r.planning_time_s))
                spent[label].append((SPENT["s"], SPENT["calls"], SPENT["rows"]))
                replans[label].append(r.replans)
                row.append(f"{label} {'ok' if r.success else 'NO'} {r.planning_time_s:.2f} rp{r.replans}")
                if label == "clearance" and n == problems[0] and s == seeds[0]:
                    print_query_cost(pl._bound, ACTIVE[0])
            print(n, s, " | ".join(row), flush=True)
    both = np.all([[ok for ok, _ in res[v]] for v in res], axis=0)
    for label in res:
        a, q = np.array(res[label]), np.array(spent[label])[both]
        print(f"{label:10s} solved {int(a[:, 0].sum())}/{len(a)}; on the {both.sum()} common runs: mean {a[both, 1].mean():.3f} s "
              f"(ratio {a[both, 1].mean() / np.array(res['shipped'])[both, 1].mean():.3f}), of which validity queries "
              f"{q[:, 0].mean():.3f} s ({q[:, 1].mean():.0f} calls, {q[:, 2].mean():.0f} rows), the rest "
              f"{a[both, 1].mean() - q[:, 0].mean():.3f} s; replans {np.mean(np.array(replans[label])[both]):.1f}")
    base, new = np.array(res["shipped"])[both, 1], np.array(res["clearance"])[both, 1]
    boot = np.random.default_rng(0).integers(0, len(base), (2000, len(base)))
    lo, hi = np.percentile(new[boot].mean(1) / base[boot].mean(1), [2.5, 97.5])
    print(f"ratio of means, 95 % paired bootstrap: {lo:.2f}-{hi:.2f}")


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 5:
        sys.exit(__doc__)
    main(a[0], Path(a[1]), float(a[2]), [int(s) for s in a[3].split(",")], [int(p) for p in a[4:]])

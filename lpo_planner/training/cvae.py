"""CVAE training on the manifold set (REFERENCE section 4).

Loss = reconstruction + beta KL; beta = beta_max * z_dim / x_dim, linearly warmed up over the
first ``warmup_steps``; AdamW, lr 1e-3, batch 256. Validation: loss on a held-out 10 % split,
early stopping on it. With ``manifold_weight`` w > 0 the loss also has
w * (mean r(D(z_post, c), c) + mean r(D(z_prior, c), c)), r the squared constraint residual of
``manifold_loss.ManifoldResidual`` (in validation too). With ``cycle_weight`` u > 0 it also has
u * mean ||mu_E(D(z, c), c) - z||^2 over z ~ N(0, I): prior draws must decode to configurations
the encoder maps back to them. Meant against the residual's gathering of the prior decodes in a
small part of the manifold, it does not stop it on the closed chain (docs/models.md). With
``mmd_weight`` m > 0 it also has m * MMD^2 between the batch's posterior samples and as many
z ~ N(0, I) (inverse multiquadratic kernel C / (C + ||x - y||^2), C = 2 dim z; the WAE-MMD
penalty of Tolstikhin et al. 2018): the aggregate posterior must cover the prior, so that the
planner's prior draws land where the data are encoded. Without it, the residual on prior
decodes moves the data to the prior's tail in one latent direction (mean -2.2, std 0.4 at
KL weight 0.03) and gathers the decodes of the rest of the prior in a safe, small cluster.
The aggregate posterior can match N(0, I) while each condition's posterior sits in a part of it
(z then encodes c too): the planner draws z ~ N(0, I) for one c, so ``mmd_conditional`` compares
(z, c) pairs, which asks for q(z | c) = N(0, I) for every c. With ``marginal_weight`` w > 0 the
loss also has w * sum over latent directions of (mean^2 + (variance - 1)^2) of the posterior
samples: the MMD kernel is too wide to see one direction collapsed to a point.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from ..networks.bundle import build_network
from ..networks.cvae import CVAE
from ..scenarios import Scenario
from .common import EarlyStopping, seed_all
from .manifold_loss import ManifoldResidual


@dataclass
class CVAEConfig:
    """Hyperparameters (reference defaults where it has them)."""

    hidden: tuple[int, ...] = (512, 512)
    steps: int = 30_000
    batch: int = 256
    lr: float = 1e-3
    beta_max: float = 0.1
    warmup_steps: int = 10_000
    val_fraction: float = 0.1
    val_every: int = 1000
    patience: int = 6
    seed: int = 0
    manifold_weight: float = 0.0
    """Weight of the decoded configurations' constraint residual in the loss (our addition,
    ``manifold_loss.py``; 0: the paper's loss). Applied to posterior decodes, and to prior
    decodes unless ``manifold_prior`` is False."""
    manifold_prior: bool = True
    """Also apply the residual to decodes of z ~ N(0, I). False: posterior decodes only."""
    cycle_weight: float = 0.0
    """Weight of the latent cycle term (module docstring; our addition, 0: the paper's loss)."""
    mmd_weight: float = 0.0
    """Weight of the aggregate-posterior MMD term (module docstring; our addition, 0: the paper's loss)."""
    mmd_conditional: bool = False
    """Compare (z, c) pairs instead of z alone: MMD^2 between (posterior sample, c) and (prior draw,
    c) over the batch, c standardised per batch, so that z must also be independent of c (module
    docstring)."""
    marginal_weight: float = 0.0
    """Weight of a per-direction moment term on the batch's posterior samples, sum over directions
    of mean^2 + (variance - 1)^2 (our addition, 0: off). The MMD kernel is too wide to see one
    direction of 13 collapsed to a point, which the residual CVAEs use to tell data from prior
    draws (docs/models.md)."""
    latent_dim: int | None = None
    """Size of z; None: the scenario's n - l (the paper's). Larger sizes reconstruct the
    closed chain better (docs/models.md)."""


@dataclass
class CVAETrainResult:
    net: CVAE
    steps: int
    best_val_loss: float
    train_time_s: float
    history: list


def _manifold_term(net: CVAE, residual: ManifoldResidual, q: torch.Tensor, c: torch.Tensor,
                   generator: torch.Generator | None = None, prior: bool = True) -> torch.Tensor:
    """mean r(D(z_post, c), c) (+ mean r(D(z_prior, c), c) with ``prior``) for a batch
    (z_post reparameterised)."""
    if generator is not None:
        generator.manual_seed(0)  # the same validation draws every time
    mu, logvar = net.encode(q, c)
    eps = torch.randn(mu.shape, generator=generator, device=mu.device)
    z_prior = torch.randn(mu.shape, generator=generator, device=mu.device)
    q_post = net.decode(mu + eps * torch.exp(0.5 * logvar), c)
    term = residual(q_post.cpu(), c.cpu()).mean()
    if prior:
        term = term + residual(net.decode(z_prior, c).cpu(), c.cpu()).mean()
    return term


def _cycle_term(net: CVAE, c: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """mean ||mu_E(D(z, c), c) - z||^2 over a batch of z ~ N(0, I), one per condition c (B, l)."""
    if generator is not None:
        generator.manual_seed(1)  # the same validation draws every time
    z = torch.randn((c.shape[0], net.latent_dim), generator=generator, device=c.device)
    mu, _ = net.encode(net.decode(z, c), c)
    return ((mu - z) ** 2).sum(-1).mean()


def mmd2(x: torch.Tensor, y: torch.Tensor, paired: bool = False) -> torch.Tensor:
    """Unbiased MMD^2 between samples x (n, d) and y (m, d), inverse multiquadratic kernel, C = 2 d.
    ``paired``: row i of x and of y share a part (the condition), so the cross term leaves out
    the pairs (i, i) as well (n = m)."""
    n, m, d = x.shape[0], y.shape[0], x.shape[1]
    kernel = lambda a, b: (2.0 * d) / (2.0 * d + torch.cdist(a, b) ** 2)
    kxx, kyy, kxy = kernel(x, x), kernel(y, y), kernel(x, y)
    cross = (kxy.sum() - kxy.diagonal().sum()) / (n * (n - 1)) if paired else kxy.mean()
    return ((kxx.sum() - kxx.diagonal().sum()) / (n * (n - 1)) + (kyy.sum() - kyy.diagonal().sum()) / (m * (m - 1))
            - 2.0 * cross)


def _posterior_samples(net: CVAE, q: torch.Tensor, c: torch.Tensor, generator: torch.Generator | None,
                       seed: int) -> torch.Tensor:
    """Reparameterised posterior samples (n, z_dim) of a batch; with ``generator`` (validation) it
    is reseeded with ``seed`` first, so that every validation draws the same noise."""
    if generator is not None:
        generator.manual_seed(seed)
    mu, logvar = net.encode(q, c)
    return mu + torch.randn(mu.shape, generator=generator, device=mu.device) * torch.exp(0.5 * logvar)


def _mmd_term(net: CVAE, q: torch.Tensor, c: torch.Tensor, generator: torch.Generator | None = None,
              conditional: bool = False) -> torch.Tensor:
    """MMD^2 between reparameterised posterior samples of a batch (n, z_dim) and as many prior
    draws; ``conditional``: between the pairs (sample, c) and (draw, c), c (n, c_dim)
    standardised over the batch."""
    posterior = _posterior_samples(net, q, c, generator, seed=2)
    prior = torch.randn(posterior.shape, generator=generator, device=posterior.device)
    if conditional:
        cs = (c - c.mean(dim=0)) / (c.std(dim=0) + 1e-6)
        return mmd2(torch.cat([posterior, cs], dim=1), torch.cat([prior, cs], dim=1), paired=True)
    return mmd2(posterior, prior)


def _marginal_term(net: CVAE, q: torch.Tensor, c: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Sum over latent directions of mean^2 + (variance - 1)^2 of the batch's reparameterised
    posterior samples (n, z_dim): 0 when every marginal has N(0, 1)'s first two moments."""
    z = _posterior_samples(net, q, c, generator, seed=3)
    return (z.mean(dim=0) ** 2 + (z.var(dim=0) - 1.0) ** 2).sum()


def _added_terms(net: CVAE, cfg: CVAEConfig, residual: ManifoldResidual | None, q: torch.Tensor, c: torch.Tensor,
                 generator: torch.Generator | None = None, mmd_rows: int | None = None) -> torch.Tensor | float:
    """The weighted sum of the loss terms that ``cfg`` switches on (our additions; 0 for the paper's
    loss). ``generator``: fixed draws (validation); ``mmd_rows``: the MMD term on the first rows only."""
    total = 0.0
    if residual is not None:
        total = total + cfg.manifold_weight * _manifold_term(net, residual, q, c, generator, cfg.manifold_prior)
    if cfg.cycle_weight > 0:
        total = total + cfg.cycle_weight * _cycle_term(net, c, generator)
    if cfg.mmd_weight > 0:
        total = total + cfg.mmd_weight * _mmd_term(net, q[:mmd_rows], c[:mmd_rows], generator, cfg.mmd_conditional)
    if cfg.marginal_weight > 0:
        total = total + cfg.marginal_weight * _marginal_term(net, q, c, generator)
    return total


def train_cvae(scenario: Scenario, q: np.ndarray, c: np.ndarray, cfg: CVAEConfig, device: torch.device,
               progress: bool = True) -> CVAETrainResult:
    """Train a CVAE on configurations q (N, nq) with conditions c (N, l)."""
    seed_all(cfg.seed)
    net = build_network("cvae", scenario, latent_dim=cfg.latent_dim, hidden=cfg.hidden).to(device)
    rng = np.random.default_rng(cfg.seed)
    order = rng.permutation(len(q))
    n_val = max(1, int(len(q) * cfg.val_fraction))
    qt = torch.as_tensor(q, dtype=torch.float32, device=device)
    ct = torch.as_tensor(c, dtype=torch.float32, device=device).reshape(len(q), -1)
    val, train = order[:n_val], order[n_val:]
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr)
    beta_full = cfg.beta_max * net.latent_dim / scenario.robot.nq
    stopper = EarlyStopping(cfg.patience)
    residual = ManifoldResidual(scenario) if cfg.manifold_weight > 0 else None
    val_gen = torch.Generator(device=device)
    t0 = time.perf_counter()
    bar = tqdm(range(1, cfg.steps + 1), desc=f"cvae {scenario.name}", disable=not progress, unit="step")
    step = 0
    for step in bar:
        idx = torch.as_tensor(rng.choice(train, cfg.batch), device=device)
        beta = beta_full * min(1.0, step / max(1, cfg.warmup_steps))
        loss, recon, kl = net.loss(qt[idx], ct[idx], beta)
        loss = loss + _added_terms(net, cfg, residual, qt[idx], ct[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % cfg.val_every == 0 or step == cfg.steps:
            net.eval()
            with torch.no_grad():
                vloss, vrec, vkl = net.loss(qt[val], ct[val], beta_full)
                # MMD on the first 2,000 held-out samples (its kernel matrices are n^2)
                vloss = vloss + _added_terms(net, cfg, residual, qt[val], ct[val], val_gen, mmd_rows=2000)
            net.train()
            bar.set_postfix(val=f"{vloss.item():.4f}", rec=f"{vrec.item():.4f}", kl=f"{vkl.item():.2f}")
            # compare only once beta is at its final value (earlier losses are not comparable)
            if step >= cfg.warmup_steps and stopper.update(step, float(vloss), net):
                break
    if stopper.best_state is None:  # too short to pass the warm-up: keep the final state
        net.eval()
        with torch.no_grad():
            stopper.update(step, float(net.loss(qt[val], ct[val], beta_full)[0]), net)
    stopper.restore(net)
    return CVAETrainResult(net.eval(), step, stopper.best, time.perf_counter() - t0, stopper.history)

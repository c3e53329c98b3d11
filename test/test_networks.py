"""Networks: shapes, gradients, save/load round trips, file checks, and that training learns."""

import numpy as np
import pytest
import torch

from lpo_planner.networks.bundle import ModelError, build_network, load_models, load_network, save_network
from lpo_planner.scenarios import load_scenario
from lpo_planner.training.cvae import CVAEConfig, train_cvae
from lpo_planner.training.scene_nets import (SceneNetConfig, SceneSamples, distance_loss, distance_val_metric,
                                             train_scene_net)


@pytest.fixture(scope="module")
def dual():
    return load_scenario("panda_dual")


@pytest.fixture(scope="module")
def single():
    return load_scenario("panda_orientation")


def _problem_configurations(scenario) -> tuple[np.ndarray, np.ndarray]:
    """The committed problems' starts and goals (2 P, nq) with their conditions (2 P, l)."""
    from lpo_planner.problems import load_problem_set

    problems = load_problem_set(scenario.name)
    return (np.concatenate([problems.starts, problems.goals]),
            np.concatenate([problems.conditions, problems.conditions]))


def _tiny_cvaes_without_and_with(scenario, q, c, term: str, weight: float, **config) -> list:
    """Two tiny CVAEs trained on (q, c), the CVAEConfig field ``term`` (a loss-term weight) at 0
    and at ``weight``; ``config``: other CVAEConfig fields of both."""
    nets = []
    for w in (0.0, weight):
        cfg = CVAEConfig(hidden=(64, 64), steps=300, batch=64, warmup_steps=100, val_every=100, patience=100,
                         **config, **{term: w})
        nets.append(train_cvae(scenario, q, c, cfg, torch.device("cpu"), progress=False).net)
    return nets


def test_shapes_and_gradient_flow(dual):
    cvae = build_network("cvae", dual, hidden=(64, 64))
    q = torch.tensor(dual.robot.random_configurations(np.random.default_rng(0), 5), dtype=torch.float32)
    c = torch.rand(5, 3) * 0.1 + torch.tensor([0.3, 0.05, 0.5])
    mu, logvar = cvae.encode(q, c)
    assert mu.shape == (5, 8) and logvar.shape == (5, 8)
    assert cvae.decode(mu, c).shape == (5, 14)
    loss, _, _ = cvae.loss(q, c, 0.1)
    loss.backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in cvae.parameters())
    for kind in ("validity", "distance"):
        net = build_network(kind, dual, hidden=(32, 32))
        grids = torch.rand(3, 32, 32, 32)
        z, cc = torch.randn(3, 7, 8), torch.rand(3, 7, 3)
        out = net(grids, z, cc)
        assert out.shape == (3, 7)
        out.sum().backward()
        assert all(p.grad is not None for p in net.parameters())
    dist = build_network("distance", dual, hidden=(32, 32))
    feats = dist.encode(torch.rand(1, 32, 32, 32))[0]
    z, c = torch.randn(10, 8), torch.rand(10, 3)
    d, g = dist.gradient(feats, z, c)
    assert d.shape == (10,) and g.shape == (10, 8) and torch.isfinite(g).all()
    # one backward pass for the batch gives each row's own gradient
    d1, g1 = dist.gradient(feats, z[3:4], c[3:4])
    assert torch.allclose(g1[0], g[3], atol=1e-6) and torch.allclose(d1[0], d[3], atol=1e-6)


def test_decoded_input_head(tmp_path, dual):
    """A head that also sees D(z, c): its gradient in z flows through the decoder, it refuses to
    run without its CVAE, and load_models wires the CVAE in."""
    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    cfg = {"hidden": [32, 32], "decoded_input": dual.robot.nq}
    dist = build_network("distance", dual, **cfg).eval()
    feats = dist.encode(torch.rand(1, 32, 32, 32))[0]
    z, c = torch.randn(6, 8), torch.rand(6, 3)
    with pytest.raises(RuntimeError, match="attach_cvae"):
        dist.gradient(feats, z, c)
    dist.attach_cvae(cvae)
    _, g = dist.gradient(feats, z, c)
    # the decoder's part of the gradient: the same head with a zeroed decoded input differs
    blind = build_network("distance", dual, **cfg).eval()
    blind.load_state_dict(dist.state_dict())
    blind.head[0].weight.data[:, -dual.robot.nq:] = 0
    blind.attach_cvae(cvae)
    _, g_blind = blind.gradient(feats, z, c)
    assert torch.isfinite(g).all() and not torch.allclose(g, g_blind)
    save_network(tmp_path, "cvae", dual, cvae, {"hidden": [32, 32]})
    save_network(tmp_path, "distance", dual, dist, cfg)
    models = load_models(tmp_path, dual, require=("cvae", "distance"))
    d_back, g_back = models.distance.gradient(feats, z, c)
    assert torch.allclose(g_back, g, atol=1e-6)
    with pytest.raises(ValueError, match="decoded joints"):
        dist.attach_cvae(build_network("cvae", load_scenario("panda_orientation"), hidden=(8,)))


def test_mlp_encoder_option(single):
    net = build_network("distance", single, encoder="mlp", hidden=(16,))
    net.eval()
    assert net(torch.rand(2, 32, 32, 32), torch.randn(2, 3, 5), torch.zeros(2, 3, 0)).shape == (2, 3)
    with pytest.raises(ValueError, match="unknown grid encoder"):
        build_network("distance", single, encoder="transformer")


def test_save_load_round_trip(tmp_path, dual):
    for kind in ("cvae", "validity", "distance"):
        cfg = {"hidden": [32, 32]}
        net = build_network(kind, dual, **cfg).eval()
        save_network(tmp_path, kind, dual, net, cfg)
        back = load_network(tmp_path, kind, dual)
        for a, b in zip(net.state_dict().values(), back.state_dict().values()):
            assert torch.equal(a, b)
    models = load_models(tmp_path, dual)
    assert models.validity is not None and models.distance is not None


def test_bad_model_files_raise_clear_errors(tmp_path, dual, single):
    with pytest.raises(ModelError, match="missing"):
        load_network(tmp_path, "cvae", dual)
    net = build_network("cvae", dual, hidden=(16,))
    path = save_network(tmp_path, "cvae", dual, net, {"hidden": [16]})
    with pytest.raises(ModelError, match="scenario is 'panda_dual'"):
        load_network(tmp_path, "cvae", single)  # mismatched scenario
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(ModelError, match="cannot be read"):
        load_network(tmp_path, "cvae", dual)
    with pytest.raises(ModelError, match="model folder missing"):
        load_models(tmp_path / "nowhere", dual)


def test_tiny_cvae_training_lowers_the_loss(single):
    from lpo_planner.constraints import project

    rng = np.random.default_rng(0)
    qs = []
    for q in single.robot.random_configurations(rng, 300):
        r = project(single.constraint, q, None)
        if r.converged:
            qs.append(r.q)
    q = np.array(qs)
    c = np.zeros((len(q), 0))
    cfg = CVAEConfig(hidden=(64, 64), steps=400, warmup_steps=100, val_every=100, patience=100)
    res = train_cvae(single, q, c, cfg, torch.device("cpu"), progress=False)
    first, last = res.history[0][1], res.best_val_loss
    assert last < first


def test_manifold_residual_is_zero_on_the_manifold_and_trains_decodes_towards_it(dual):
    """The torch residual vanishes on committed starts and goals, grows off them, and a tiny
    CVAE trained with it decodes prior samples closer to the closed-chain manifold."""
    from lpo_planner.training.manifold_loss import ManifoldResidual

    q, c = _problem_configurations(dual)
    residual = ManifoldResidual(dual)
    qt, ct = torch.as_tensor(q, dtype=torch.float32), torch.as_tensor(c, dtype=torch.float32)
    assert residual(qt, ct).max().item() < 1e-5
    off = (qt + 0.1).requires_grad_(True)
    r_off = residual(off, ct)
    assert r_off.min().item() > 1e-3
    r_off.sum().backward()
    assert torch.isfinite(off.grad).all() and off.grad.abs().max().item() > 0

    medians = []
    for net in _tiny_cvaes_without_and_with(dual, q, c, "manifold_weight", 1.0):
        with torch.no_grad():
            z = torch.randn(len(q), dual.latent_dim, generator=torch.Generator().manual_seed(1))
            medians.append(residual(net.decode(z, ct), ct).median().item())
    assert medians[1] < 0.5 * medians[0], medians


def test_manifold_term_leaves_out_prior_decodes_on_request(dual, capsys):
    """``manifold_prior=False`` (train --cvae-manifold-posterior-only) drops exactly the prior
    decodes' residual from the CVAE's manifold term, and the CLI refuses it without a weight."""
    from lpo_planner.cli import main
    from lpo_planner.problems import load_problem_set
    from lpo_planner.training.cvae import _manifold_term
    from lpo_planner.training.manifold_loss import ManifoldResidual

    problems = load_problem_set(dual.name)
    qt = torch.as_tensor(problems.starts[:16], dtype=torch.float32)
    ct = torch.as_tensor(problems.conditions[:16], dtype=torch.float32)
    net = build_network("cvae", dual, hidden=(32, 32)).eval()
    residual = ManifoldResidual(dual)
    with torch.no_grad():
        both = _manifold_term(net, residual, qt, ct, torch.Generator(), prior=True).item()
        post = _manifold_term(net, residual, qt, ct, torch.Generator(), prior=False).item()
        gen = torch.Generator().manual_seed(0)
        mu, _ = net.encode(qt, ct)
        torch.randn(mu.shape, generator=gen)  # the posterior noise comes first
        prior_part = residual(net.decode(torch.randn(mu.shape, generator=gen), ct), ct).mean().item()
    assert prior_part > 0 and both == pytest.approx(post + prior_part, rel=1e-5)
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--cvae-manifold-posterior-only"]) == 2
    assert "--cvae-manifold-posterior-only needs --cvae-manifold-weight" in capsys.readouterr().err


@pytest.mark.parametrize("loss", ["mse", "l1"])
def test_tiny_distance_training_lowers_the_error(single, loss):
    """The paper's MSE and the L1 loss (the bar's metric, ``SceneNetConfig.loss``) both learn a
    synthetic, learnable target: d = first latent coordinate scaled by the grid's mean."""
    from lpo_planner.training.scene_nets import DISTANCE_LOSSES

    gen = torch.Generator().manual_seed(0)
    grids = torch.rand(8, 32, 32, 32, generator=gen) * 0.5
    z = [torch.randn(40, 5, generator=gen) for _ in range(8)]
    y = [0.1 * zi[:, 0] + g.mean() for zi, g in zip(z, grids)]
    data = SceneSamples(grids, z, [torch.zeros(40, 0)] * 8, y)
    net = build_network("distance", single, hidden=(64, 64))
    cfg = SceneNetConfig(hidden=(64, 64), steps=150, scenes_per_batch=2, samples_per_scene=20, val_every=50,
                         patience=100, lr=3e-3, val_fraction=0.25, loss=loss)
    res = train_scene_net(net, data, DISTANCE_LOSSES[cfg.loss], distance_val_metric, cfg, "test", progress=False)
    assert res.history[-1][1] < res.history[0][1]
    assert res.best_val < 0.05


def test_distance_losses_are_what_they_say_and_unknown_ones_are_named():
    from lpo_planner.training.scene_nets import DISTANCE_LOSSES

    pred, target = torch.tensor([3.0, 0.0]), torch.tensor([0.0, 1.0])
    assert DISTANCE_LOSSES["l1"](pred, target).item() == pytest.approx(2.0)
    assert DISTANCE_LOSSES["mse"](pred, target).item() == pytest.approx(5.0)
    assert DISTANCE_LOSSES["mse"] is distance_loss
    with pytest.raises(ValueError, match="unknown distance loss 'huber'"):
        SceneNetConfig(loss="huber")


@pytest.mark.parametrize("decoded", [False, True])
def test_numpy_validity_head_matches_torch(dual, decoded):
    """The planner's numpy copy of the validity head (and of the decoder it may take) computes
    the same logits as the torch network."""
    from lpo_planner.planning.latent_models import NumpyHead

    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    net = build_network("validity", dual, hidden=(16, 16), decoded_input=dual.robot.nq if decoded else 0).eval()
    net.attach_cvae(cvae)
    c = torch.tensor([[0.32, 0.07, 0.55]])
    feats = net.encode(torch.rand(1, 32, 32, 32))[0]
    z = torch.randn(9, 8)
    with torch.no_grad():
        want = net.head_forward(feats, z, c.expand(9, -1)).double().numpy()
    got = NumpyHead(net, feats, c, cvae).logit(z.double().numpy())
    assert np.allclose(got, want, atol=1e-4)


def test_a_newton_validity_head_sees_the_projection_iterate_in_torch_numpy_and_on_disk(tmp_path, dual):
    """A validity head with newton_steps takes the iterate after those Newton steps from
    D(z, c): computed by the head, passed precomputed, or by the planner's numpy copy, the
    logits agree; the setting survives save/load; and the input matters (changing the iterate
    changes the logit)."""
    from lpo_planner.constraints import newton_iterates
    from lpo_planner.networks.bundle import load_models, save_network
    from lpo_planner.planning.latent_models import NumpyHead

    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    cfg = {"hidden": [16, 16], "decoded_input": dual.robot.nq, "newton_steps": 1}
    net = build_network("validity", dual, **cfg).eval()
    net.attach_cvae(cvae)
    c = torch.tensor([[0.32, 0.07, 0.55]])
    z = torch.randn(6, 8, generator=torch.Generator().manual_seed(3))
    with pytest.raises(RuntimeError, match="attach_constraint"):
        net.head_forward(net.encode(torch.zeros(1, 32, 32, 32))[0], z, c.expand(6, -1))
    net.attach_constraint(dual.constraint)
    grid = torch.rand(1, 32, 32, 32, generator=torch.Generator().manual_seed(4))
    feats = net.encode(grid)[0]
    with torch.no_grad():
        q_hat = cvae.decode(z, c.expand(6, -1)).double().numpy()
        q_1 = newton_iterates(dual.constraint, q_hat, c[0].double().numpy(), 1)
        own = net.head_forward(feats, z, c.expand(6, -1)).double().numpy()
        given = net.head_forward(feats, z, c.expand(6, -1), torch.as_tensor(q_1, dtype=torch.float32)).double().numpy()
        moved = net.head_forward(feats, z, c.expand(6, -1), torch.as_tensor(q_hat, dtype=torch.float32)).double().numpy()
    assert np.allclose(own, given, atol=1e-5)
    assert not np.allclose(own, moved, atol=1e-3)  # the iterate is an input, not ignored
    assert np.abs(q_1 - q_hat).max() > 1e-3  # one step moved the decodes
    assert np.allclose(NumpyHead(net, feats, c, cvae).logit(z.double().numpy()), own, atol=1e-4)
    save_network(tmp_path, "cvae", dual, cvae, {"hidden": [32, 32]})
    save_network(tmp_path, "validity", dual, net, cfg)
    loaded = load_models(tmp_path, dual, require=("cvae", "validity"))
    assert loaded.validity.newton_steps == 1
    with torch.no_grad():
        again = loaded.validity.head_forward(loaded.validity.encode(grid)[0], z, c.expand(6, -1)).double().numpy()
    assert np.allclose(again, own, atol=1e-5)
    with pytest.raises(ValueError, match="newton_steps"):
        build_network("validity", dual, hidden=(16,), decoded_input=0, newton_steps=1)


def test_a_newton_validity_head_works_without_a_condition(single):
    """The single arm has no condition (c of size 0): the head still finds its iterates, in
    torch (scene-batched shapes) and in the planner's numpy copy."""
    from lpo_planner.planning.latent_models import NumpyHead

    cvae = build_network("cvae", single, hidden=(32, 32)).eval().requires_grad_(False)
    net = build_network("validity", single, hidden=(16, 16), decoded_input=single.robot.nq, newton_steps=2).eval()
    net.attach_cvae(cvae)
    net.attach_constraint(single.constraint)
    grid = torch.rand(2, 32, 32, 32, generator=torch.Generator().manual_seed(5))
    z = torch.randn(2, 5, 5, generator=torch.Generator().manual_seed(6))
    with torch.no_grad():
        batched = net(grid, z, torch.zeros(2, 5, 0))
        feats = net.encode(grid[:1])[0]
    assert batched.shape == (2, 5) and torch.isfinite(batched).all()
    got = NumpyHead(net, feats, torch.zeros(1, 0), cvae).logit(z[0].double().numpy())
    assert np.allclose(got, batched[0].double().numpy(), atol=1e-4)


def test_scene_batches_keep_each_sample_with_its_newton_iterate():
    """Training batches and subsets pick a sample's precomputed iterate with its z and label."""
    from lpo_planner.training.scene_nets import _batch

    z = [torch.arange(20.0).reshape(10, 2) + 100 * s for s in range(3)]
    q = [zi[:, :1].repeat(1, 4) * 2 for zi in z]  # iterate = 2 z_0, so rows can be matched
    data = SceneSamples(torch.zeros(3, 32, 32, 32), z, [torch.zeros(10, 0)] * 3, [zi[:, 0] for zi in z], q).subset([2, 0])
    grids, zb, _, yb, qb = _batch(data, np.array([1, 0]), 7, np.random.default_rng(0))
    assert qb.shape == (2, 7, 4)
    assert torch.equal(qb[..., 0], 2 * zb[..., 0]) and torch.equal(yb, zb[..., 0])
    assert zb[1].min() >= 200  # subset index 0 is scene 2


@pytest.mark.parametrize("decoded", [False, True])
def test_numpy_distance_gradient_encoder_and_decoder_match_torch(dual, decoded):
    """The planner's hand-written backward pass gives torch's d_min and grad_z P (through the
    decoder too, for a head that takes D(z, c)); its numpy decoder gives torch's D(z, c)."""
    from lpo_planner.planning.latent_models import NumpyDecoder, NumpyDistanceGradient, NumpyEncoder

    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    net = build_network("distance", dual, hidden=(24, 16, 16), decoded_input=dual.robot.nq if decoded else 0).eval()
    net.attach_cvae(cvae)
    c = torch.tensor([[0.45, 0.03, 1.1]])
    feats = net.encode(torch.rand(1, 32, 32, 32))[0].detach()
    z = torch.randn(7, 8)
    d_want, g_want = net.gradient(feats, z, c.expand(7, -1))
    d_got, g_got = NumpyDistanceGradient(net, feats, c, cvae)(z.double().numpy())
    assert np.allclose(d_got, d_want.double().numpy(), atol=1e-4)
    assert g_want.abs().max().item() > 1e-3  # a real gradient, not zeros
    assert np.allclose(g_got, g_want.double().numpy(), atol=1e-4)
    with torch.no_grad():
        q_want = cvae.decode(z, c.expand(7, -1)).double().numpy()
    assert np.allclose(NumpyDecoder(cvae, c).radians(z.double().numpy()), q_want, atol=1e-4)
    with torch.no_grad():
        z_want = cvae.encode(torch.as_tensor(q_want, dtype=torch.float32), c.expand(7, -1))[0].double().numpy()
    assert np.allclose(NumpyEncoder(cvae, c).mean(q_want), z_want, atol=1e-4)


def _box_sdf(scenario, lo: tuple, hi: tuple):
    """The SDF of one occupied block of cells [lo, hi) of the scenario's grid."""
    from lpo_planner.sdf import SignedDistanceField

    occupancy = np.zeros(scenario.grid.shape, dtype=bool)
    occupancy[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
    return SignedDistanceField.from_occupancy(occupancy, scenario.grid)


def test_an_envelope_distance_head_takes_the_decodes_clearance_in_torch_numpy_and_on_disk(tmp_path, dual):
    """A distance head with envelope_input also takes the clearance of D(z, c)'s envelope in
    the scene's SDF: computed by the head (from the SDF) or passed precomputed, the outputs
    agree; the input matters; grad_z P flows through it (torch against finite differences,
    and the planner's numpy copy against torch); the setting survives save/load."""
    from lpo_planner.networks.bundle import load_models, save_network
    from lpo_planner.planning.latent_models import NumpyDistanceGradient
    from lpo_planner.data.generate import envelope_min_distance

    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    cfg = {"hidden": [16, 16], "decoded_input": dual.robot.nq, "envelope_input": True}
    net = build_network("distance", dual, **cfg).eval()
    net.attach_cvae(cvae)
    sdf = _box_sdf(dual, (10, 8, 8), (20, 24, 20))
    c = torch.tensor([[0.32, 0.07, 0.55]])
    z = torch.randn(6, 8, generator=torch.Generator().manual_seed(3))
    cz = c.expand(6, -1)
    with pytest.raises(RuntimeError, match="attach_envelope"):
        net.envelope_clearance(z, cz, sdf)
    net.attach_envelope(dual)
    feats = net.encode(torch.tensor(sdf.values_m[None], dtype=torch.float32))[0].detach()
    with pytest.raises(ValueError, match="sdf"):
        net.head_forward(feats, z, cz)
    with torch.no_grad():
        clearance = net.envelope_clearance(z, cz, sdf)
        q_hat = cvae.decode(z, cz).double().numpy()
        own = net.head_forward(feats, z, cz, sdf=sdf).double().numpy()
        given = net.head_forward(feats, z, cz, clearance).double().numpy()
        moved = net.head_forward(feats, z, cz, clearance + 0.1).double().numpy()
    # the clearance is the label's formula at the decode
    assert np.allclose(clearance.double().numpy(), envelope_min_distance(dual, sdf, q_hat, cz.double().numpy()), atol=1e-5)
    zg = z.clone().requires_grad_(True)
    (g_clearance,) = torch.autograd.grad(net.envelope_clearance(zg, cz, sdf).sum(), zg)
    assert g_clearance.abs().max() > 1e-3  # the clearance moves with z: the test sees its chain
    assert np.allclose(own, given, atol=1e-5)
    assert not np.allclose(own, moved, atol=1e-3)  # the clearance is an input, not ignored
    d_want, g_want = net.gradient(feats, z, cz, sdf)
    # torch's gradient against central differences along each latent axis (float32 network)
    eps = 1e-2
    for k in range(3):
        step = torch.zeros(8)
        step[k] = eps
        with torch.no_grad():
            fd = (net.head_forward(feats, z + step, cz, sdf=sdf) - net.head_forward(feats, z - step, cz, sdf=sdf)) / (2 * eps)
        assert np.allclose(fd.numpy(), g_want[:, k].numpy(), atol=2e-3)
    with pytest.raises(ValueError, match="sdf"):
        NumpyDistanceGradient(net, feats, c, cvae)
    d_got, g_got = NumpyDistanceGradient(net, feats, c, cvae, sdf)(z.double().numpy())
    assert np.allclose(d_got, d_want.double().numpy(), atol=1e-4)
    assert np.allclose(g_got, g_want.double().numpy(), atol=1e-4)
    save_network(tmp_path, "cvae", dual, cvae, {"hidden": [32, 32]})
    save_network(tmp_path, "distance", dual, net, cfg)
    loaded = load_models(tmp_path, dual, require=("cvae", "distance"))
    assert loaded.distance.envelope_input
    with torch.no_grad():
        again = loaded.distance.head_forward(feats, z, cz, sdf=sdf).double().numpy()
    assert np.allclose(again, own, atol=1e-5)
    with pytest.raises(ValueError, match="envelope_input"):
        build_network("distance", dual, hidden=(16,), decoded_input=0, envelope_input=True)


def test_training_samples_carry_each_scenes_own_clearances(dual, capsys):
    """The trainer precomputes an envelope head's input per scene from that scene's SDF (two
    scenes, the same z: different clearances), and the CLI refuses the input on the paper's
    heads."""
    from lpo_planner.cli import main
    from lpo_planner.training.pipeline import _samples

    cvae = build_network("cvae", dual, hidden=(32, 32)).eval().requires_grad_(False)
    net = build_network("distance", dual, hidden=(16,), decoded_input=dual.robot.nq, envelope_input=True).eval()
    net.attach_cvae(cvae)
    net.attach_envelope(dual)
    sdfs = [_box_sdf(dual, (10, 8, 8), (20, 24, 20)), _box_sdf(dual, (0, 0, 0), (4, 4, 4))]
    z = np.random.default_rng(1).normal(size=(5, 8)).astype(np.float32)
    c = np.tile([0.32, 0.07, 0.55], (5, 1)).astype(np.float32)
    rows = [(z, c, np.zeros(5)), (z, c, np.zeros(5))]
    data = _samples(np.stack([f.values_m for f in sdfs]), rows, envelope_head=net, grid_spec=dual.grid)
    for got, sdf in zip(data.extra, sdfs):
        with torch.no_grad():
            want = net.envelope_clearance(torch.as_tensor(z), torch.as_tensor(c), sdf)
        assert torch.allclose(got, want, atol=1e-5)
    assert not torch.allclose(data.extra[0], data.extra[1], atol=1e-3)
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--distance-envelope-input", "--paper-heads"]) == 2
    assert "--distance-envelope-input needs the D(z, c) heads" in capsys.readouterr().err


def test_cached_validity_labels_share_one_array(tmp_path, single):
    """Cached labels are sliced from one array per field: reading the npz field once per scene
    kept a full decompressed copy alive per slice (2000 scenes ran out of 24 GB)."""
    from lpo_planner.training.pipeline import TrainConfig, _validity_labels, cvae_cache_key

    cvae = build_network("cvae", single, hidden=(8,))
    key = cvae_cache_key(cvae)
    counts = np.array([3, 2, 4])
    n = int(counts.sum())
    np.savez_compressed(tmp_path / "validity_train.npz", cvae_key=key, counts=counts,
                        z=np.arange(n * 5.0).reshape(n, 5), c=np.zeros((n, 0)), valid=np.arange(n) % 2 == 0)
    rows = _validity_labels(single, cvae, [None] * 3, tmp_path, "train", TrainConfig())
    assert [len(r[0]) for r in rows] == [3, 2, 4] and rows[1][0][0, 0] == 15.0
    assert rows[0][0].base is rows[2][0].base and rows[0][2].base is rows[1][2].base


def test_the_label_cache_is_keyed_by_labels_per_class_and_test_scenes_keep_100(tmp_path, single, monkeypatch):
    """train --validity-labels-per-class: a cache of another per-class count (old caches: 100) is
    redrawn, not reused; the test split always keeps 100 per class (comparable held-out scores)."""
    from lpo_planner.training import pipeline
    from lpo_planner.training.validity_labels import ValidityLabels

    cvae = build_network("cvae", single, hidden=(8,))
    key = pipeline.cvae_cache_key(cvae)
    counts = np.array([2, 2])
    np.savez_compressed(tmp_path / "validity_train.npz", cvae_key=key, counts=counts, z=np.zeros((4, 5)),
                        c=np.zeros((4, 0)), valid=np.array([True, False, True, False]))
    calls = []

    def fake_labels(scenario, cvae, config, seeds, boxes, per_class, workers, desc):
        calls.append((desc, per_class))
        return [ValidityLabels(np.ones((2 * per_class, 5)), np.zeros((2 * per_class, 0)),
                               np.arange(2 * per_class) < per_class) for _ in seeds]

    monkeypatch.setattr(pipeline, "validity_labels_for_scenes", fake_labels)
    scenes = type("Scenes", (), {"seeds": [0, 1], "boxes": [[], []], "__len__": lambda self: 2})()
    assert [len(r[0]) for r in pipeline._validity_labels(single, cvae, scenes, tmp_path, "train", pipeline.TrainConfig())] \
        == [2, 2] and not calls  # the old cache holds 100 per class: reused
    cfg = pipeline.TrainConfig(validity_labels_per_class=3)
    rows = pipeline._validity_labels(single, cvae, scenes, tmp_path, "train", cfg)
    assert calls == [("validity labels (train)", 3)] and [len(r[0]) for r in rows] == [6, 6]
    assert int(np.load(tmp_path / "validity_train.npz")["per_class"]) == 3
    pipeline._validity_labels(single, cvae, scenes, tmp_path, "train", cfg)
    assert len(calls) == 1  # now cached with per_class 3
    pipeline._validity_labels(single, cvae, scenes, tmp_path, "test", cfg)
    assert calls[-1] == ("validity labels (test)", pipeline.TEST_LABELS_PER_CLASS)


def test_a_latent_size_other_than_n_minus_l_round_trips_and_mismatches_are_named(tmp_path, dual):
    """CVAEConfig.latent_dim: the CVAE and its heads carry their own z size; the loader rebuilds
    it from the file and refuses heads whose z size is not the CVAE's."""
    cvae = build_network("cvae", dual, latent_dim=11, hidden=(16,))
    assert cvae.encode(torch.zeros(2, dual.robot.nq), torch.zeros(2, 3))[0].shape == (2, 11)
    save_network(tmp_path, "cvae", dual, cvae, {"hidden": [16]})
    for kind in ("validity", "distance"):
        save_network(tmp_path, kind, dual, build_network(kind, dual, latent_dim=11, hidden=(8,)), {"hidden": [8]})
    models = load_models(tmp_path, dual)
    assert models.cvae.latent_dim == models.validity.latent_dim == models.distance.latent_dim == 11
    save_network(tmp_path, "distance", dual, build_network("distance", dual, hidden=(8,)), {"hidden": [8]})
    with pytest.raises(ModelError, match="distance.pt: latent_dim is 8, but cvae.pt has 11"):
        load_models(tmp_path, dual)
    with pytest.raises(ValueError, match="latent_dim must be >= 1"):
        build_network("cvae", dual, latent_dim=0)


def test_cycle_term_maps_prior_draws_back_and_training_lowers_it(dual, capsys):
    """The latent cycle term is mean ||mu_E(D(z, c), c) - z||^2 on z ~ N(0, I); a tiny CVAE
    trained with it maps fresh prior draws back closer to themselves than one trained without,
    and the CLI refuses a negative weight."""
    from lpo_planner.cli import main
    from lpo_planner.training.cvae import _cycle_term

    q, c = _problem_configurations(dual)
    ct = torch.as_tensor(c, dtype=torch.float32)
    net = build_network("cvae", dual, hidden=(32, 32)).eval()
    with torch.no_grad():
        term = _cycle_term(net, ct, torch.Generator()).item()
        z = torch.randn((len(c), net.latent_dim), generator=torch.Generator().manual_seed(1))
        mu, _ = net.encode(net.decode(z, ct), ct)
    assert term == pytest.approx(((mu - z) ** 2).sum(-1).mean().item(), rel=1e-5)

    errors = []
    for net in _tiny_cvaes_without_and_with(dual, q, c, "cycle_weight", 1.0):
        with torch.no_grad():
            errors.append(_cycle_term(net, ct, torch.Generator()).item())
    assert errors[1] < 0.5 * errors[0], errors
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--cvae-cycle-weight", "-1"]) == 2
    assert "--cvae-cycle-weight must be >= 0" in capsys.readouterr().err


def test_mmd_term_tells_a_shifted_posterior_and_training_pulls_it_to_the_prior(dual, capsys):
    """mmd2 is near 0 for two prior samples and clearly positive for a shift of 2 in one
    direction (what the residual loss alone does to the closed chain's posterior); a tiny CVAE
    trained with the term has a smaller held-out MMD than one without; the CLI refuses a
    negative weight."""
    from lpo_planner.cli import main
    from lpo_planner.training.cvae import _mmd_term, mmd2

    gen = torch.Generator().manual_seed(0)
    x, y = torch.randn(256, 11, generator=gen), torch.randn(256, 11, generator=gen)
    shifted = x.clone()
    shifted[:, 1] = -2.2 + 0.4 * shifted[:, 1]
    assert abs(mmd2(x, y).item()) < 0.01 < 0.05 < mmd2(shifted, y).item()

    q, c = _problem_configurations(dual)
    qt, ct = torch.as_tensor(q, dtype=torch.float32), torch.as_tensor(c, dtype=torch.float32)
    values = []
    for net in _tiny_cvaes_without_and_with(dual, q, c, "mmd_weight", 30.0, beta_max=0.001):  # weak KL
        with torch.no_grad():
            values.append(_mmd_term(net, qt, ct, torch.Generator()).item())
    assert values[1] < 0.5 * values[0], values
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--cvae-mmd-weight", "-1"]) == 2
    assert "--cvae-mmd-weight must be >= 0" in capsys.readouterr().err


def test_conditional_mmd_tells_a_latent_that_encodes_the_condition(dual, capsys):
    """Two latents, both N(0, I) in aggregate: one independent of c, one whose direction 3 is
    nearly a function of c (what the residual + MMD CVAEs learn on the closed chain). The
    aggregate MMD^2 cannot tell them apart; the paired MMD^2 of (z, c) against (prior, c) can, and
    it is near 0 for the independent latent. The CLI refuses the flag without an MMD weight."""
    from lpo_planner.cli import main
    from lpo_planner.training.cvae import mmd2

    gen = torch.Generator().manual_seed(0)
    indep, dep, aggregate = [], [], []
    for _ in range(5):
        c = torch.randn(1024, 3, generator=gen)
        cs = (c - c.mean(0)) / c.std(0)
        prior, z = torch.randn(1024, 13, generator=gen), torch.randn(1024, 13, generator=gen)
        encodes = z.clone()
        encodes[:, 3] = 0.99 * c.sum(1) / 3 ** 0.5 + 0.14 * z[:, 3]
        indep.append(mmd2(torch.cat([z, cs], 1), torch.cat([prior, cs], 1), paired=True).item())
        dep.append(mmd2(torch.cat([encodes, cs], 1), torch.cat([prior, cs], 1), paired=True).item())
        aggregate.append(mmd2(encodes, prior).item())
    assert abs(np.mean(indep)) < 0.0002 and abs(np.mean(aggregate)) < 0.0002, (indep, aggregate)
    assert min(dep) > 0.0005 > max(indep), (dep, indep)
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--cvae-mmd-conditional"]) == 2
    assert "--cvae-mmd-conditional needs --cvae-mmd-weight > 0" in capsys.readouterr().err


def test_marginal_term_sees_one_collapsed_latent_direction(dual, capsys):
    """Posterior samples N(0, I) in 13 directions score near 0; the same with one direction
    collapsed to a point (what a residual + MMD CVAE learned on the closed chain) score about 1,
    where the aggregate MMD^2 barely moves. The CLI refuses a negative weight."""
    from lpo_planner.cli import main
    from lpo_planner.training.cvae import _marginal_term, mmd2

    class Fixed:  # an encoder that returns given posterior means and log-variances
        def __init__(self, mu, logvar):
            self.mu, self.logvar = mu, logvar

        def encode(self, q, c):
            return self.mu, self.logvar

    gen = torch.Generator().manual_seed(0)
    mu = torch.randn(1024, 13, generator=gen)
    collapsed = mu.clone()
    collapsed[:, 9] = 0.0
    tiny = torch.full((1024, 13), -30.0)  # posterior sd ~ 3e-7: the samples are the means
    good = _marginal_term(Fixed(mu, tiny), None, None, torch.Generator()).item()
    bad = _marginal_term(Fixed(collapsed, tiny), None, None, torch.Generator()).item()
    assert good < 0.1 < 0.9 < bad < 1.1, (good, bad)
    prior = torch.randn(1024, 13, generator=gen)
    assert mmd2(collapsed, prior).item() < 0.02
    assert main(["train", "--scenario", dual.name, "--data", "nowhere", "--out", "nowhere",
                 "--cvae-marginal-weight", "-1"]) == 2
    assert "--cvae-marginal-weight must be >= 0" in capsys.readouterr().err

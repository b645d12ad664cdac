"""The world models: their terms against closed forms, the six variants, and bad data."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.conftest import QUICK, synthetic_dataset
from tsnvae_lite import models, train
from tsnvae_lite.models import DataShapeError
from tsnvae_lite.models.base import transition_noise
from tsnvae_lite.models.distributions import gaussian_kl, gaussian_log_likelihood, rsample
from tsnvae_lite.models.networks import ConvEncoder, GaussianHead, KeypointEncoder, PooledEncoder
from tsnvae_lite.models.tactile import additional_kl
from tsnvae_lite.models.transition import (
    acceleration_from_velocity,
    finite_velocity,
    newtonian_transition_mean,
    transition_mean,
)

torch.set_default_dtype(torch.float32)


def _gaussians(seed: int = 0, shape=(5, 3)):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(shape, generator=g, dtype=torch.float64),
            torch.rand(shape, generator=g, dtype=torch.float64) + 0.1,
            torch.randn(shape, generator=g, dtype=torch.float64),
            torch.rand(shape, generator=g, dtype=torch.float64) + 0.1)


def test_gaussian_kl_matches_the_closed_form():
    mq, sq, mp, sp = _gaussians()
    expected = torch.log(sp / sq) + (sq ** 2 + (mq - mp) ** 2) / (2 * sp ** 2) - 0.5
    assert torch.allclose(gaussian_kl(mq, sq, mp, sp), expected, rtol=1e-12)
    assert torch.allclose(gaussian_kl(mq, sq, mq, sq), torch.zeros_like(mq), atol=1e-15)


def test_gaussian_kl_matches_a_monte_carlo_estimate():
    g = torch.Generator().manual_seed(1)
    x = 0.3 + 0.5 * torch.randn(400_000, generator=g, dtype=torch.float64)
    estimate = (gaussian_log_likelihood(x, torch.tensor(0.3, dtype=torch.float64), 0.5)
                - gaussian_log_likelihood(x, torch.tensor(-0.2, dtype=torch.float64), 0.8)).mean()
    exact = gaussian_kl(*(torch.tensor(v, dtype=torch.float64) for v in (0.3, 0.5, -0.2, 0.8)))
    assert float(estimate) == pytest.approx(float(exact), abs=5e-3)


def test_gaussian_kl_is_unchanged_by_the_unit():
    """Why the models may compute in mm: scaling every mean and std alike leaves the KL as it is."""
    mq, sq, mp, sp = _gaussians(2)
    in_metres = gaussian_kl(mq * 1e-4, sq * 1e-4, mp * 1e-4, sp * 1e-4)
    assert torch.allclose(in_metres, gaussian_kl(mq, sq, mp, sp), rtol=1e-9)


def test_gaussian_log_likelihood_matches_the_density():
    x, _, mean, std = _gaussians(3)
    expected = -0.5 * ((x - mean) / std) ** 2 - torch.log(std) - 0.5 * math.log(2 * math.pi)
    assert torch.allclose(gaussian_log_likelihood(x, mean, std), expected, rtol=1e-12)
    assert float(gaussian_log_likelihood(torch.tensor(0.0), torch.tensor(0.0), 1.0)) == pytest.approx(
        -0.5 * math.log(2 * math.pi))


def test_rsample_is_seeded_and_has_the_moments():
    mean, std = torch.full((200_000,), 2.0, dtype=torch.float64), torch.full((200_000,), 0.5, dtype=torch.float64)
    a = rsample(mean, std, torch.Generator().manual_seed(0))
    assert torch.equal(a, rsample(mean, std, torch.Generator().manual_seed(0)))
    assert float(a.mean()) == pytest.approx(2.0, abs=0.01) and float(a.std()) == pytest.approx(0.5, abs=0.01)


def test_additional_kl_is_the_two_kls_to_the_grasp_prior():
    mq, sq, mp, sp = _gaussians(4)
    sigma = torch.full_like(sq, 1.5)
    expected = (gaussian_kl(mq, sq, 0 * mq, sigma) + gaussian_kl(mp, sp, 0 * mp, sigma)).sum(-1)
    assert torch.allclose(additional_kl(mq, sq, mp, sp, 1.5), expected)
    zero, spread = torch.zeros(2), torch.full((2,), 1.5)
    assert float(additional_kl(zero, spread, zero, spread, 1.5)) == pytest.approx(0.0, abs=1e-7)


def test_newtonian_transition_with_fixed_matrices_reproduces_the_velocity_commands():
    rng = np.random.default_rng(0)
    u = rng.uniform(-0.01, 0.01, size=(4, 6, 2))  # velocity commands, m/s
    dt = 0.5
    x = np.concatenate([np.zeros((4, 1, 2)), np.cumsum(u * dt, axis=1)], axis=1)  # what the arm does
    a = acceleration_from_velocity(u, dt)
    v = np.concatenate([np.zeros((4, 1, 2)), finite_velocity(x[:, 1:-1], x[:, :-2], dt)], axis=1)  # v_0 = 0
    mean, v_next = newtonian_transition_mean(x[:, :-1], v, a, dt)  # A = 0, B = 0, C = 1
    assert np.allclose(mean, x[:, 1:]) and np.allclose(v_next, u)
    assert np.allclose(mean, transition_mean(x[:, :-1], u, dt))  # the same as TS-NVAE's prior mean
    assert torch.allclose(acceleration_from_velocity(torch.as_tensor(u), dt), torch.as_tensor(a))


def test_newtonian_transition_uses_a_b_c():
    mean, v_next = newtonian_transition_mean(np.array([1.0]), np.array([2.0]), np.array([3.0]), 0.5,
                                             a=np.array([-1.0]), b=np.array([-2.0]), c=np.array([4.0]))
    assert v_next == pytest.approx(2.0 + 0.5 * (-1.0 - 4.0 + 12.0)) and mean == pytest.approx(1.0 + 0.5 * v_next)
    with pytest.raises(ValueError, match="dt"):
        newtonian_transition_mean(1.0, 0.0, 0.0, 0.0)


def test_variants_are_the_papers_table():
    assert list(models.VARIANTS) == ["ts-nvae", "nvae", "nvae-trainabc", "nvae-tactile", "ts-nvae-sigma1",
                                     "ts-nvae-noaddkl"]  # Table I's order
    ts = models.variant("ts-nvae")
    assert (ts.sigma_x, ts.sigma_g, ts.dt, ts.transition, ts.additional_kl) == (1e-4, 1.5e-3, 0.5, "velocity", True)
    assert ts.internal_unit == pytest.approx(1e-2)  # cm: σ_x is 0.01 internal units
    assert models.variant("ts-nvae-sigma1").sigma_x == 1.0
    assert not models.variant("ts-nvae-noaddkl").additional_kl
    nvae = models.variant("nvae")
    assert ((nvae.transition, nvae.trainable_abc, nvae.tactile, nvae.standard_normal_kl)
            == ("newtonian", False, False, True))
    assert models.variant("nvae-trainabc").trainable_abc and models.variant("nvae-tactile").tactile
    with pytest.raises(ValueError, match="use one of"):
        models.variant("ts-vae")
    with pytest.raises(ValueError, match="keypoint_dilations=\\(0, 2\\)"):
        models.variant("ts-nvae", keypoint_dilations=(0, 2))
    with pytest.raises(ValueError, match="keypoints=0: give at least 1"):
        models.variant("ts-nvae", keypoints=0)
    assert models.build("ts-nvae", keypoints=24).camera_encoder.features == 48
    with pytest.raises(ValueError, match="camera_encoder='resnet'"):
        models.variant("ts-nvae", camera_encoder="resnet")


def test_units_convert_exactly_at_the_boundary():
    model = models.build("ts-nvae")
    x = np.array([0.0123456789, -0.0250000001])
    assert np.allclose(model.to_metres(model.to_internal(x)), x, rtol=1e-15, atol=0)
    assert model.to_internal(1e-4) == pytest.approx(0.01)


def test_the_latent_origin_moves_the_latent_and_nothing_else():
    """The origin parameter shifts q(x|I) and p(I|x) together: no term of L_x or L_z changes but the two
    that place the origin, eq:additional_kl and (through p(x_g|z), which does not shift) KL(q(x_g|I_g) ‖ p(x_g|z))."""
    dataset = synthetic_dataset(episodes=2, steps=4)
    torch.manual_seed(0)
    model = models.build("ts-nvae")
    model.fit_normaliser(dataset.tactile)
    batch = model.batch(dataset.camera, dataset.action, dataset.tactile)
    with torch.no_grad():
        before = model.loss(batch, torch.Generator().manual_seed(1))[1]
        latent = model.camera_posterior_of(batch.camera)[0]
        model.latent_origin += torch.tensor([0.3, -0.2])
        after = model.loss(batch, torch.Generator().manual_seed(1))[1]
        torch.testing.assert_close(model.camera_posterior_of(batch.camera)[0], latent + torch.tensor([0.3, -0.2]))
    for term in ("nll", "kl", "z_nll"):
        assert float(after[term]) == pytest.approx(float(before[term]), rel=1e-4), term
    assert float(after["add_kl"]) != pytest.approx(float(before["add_kl"]), rel=1e-3)


@pytest.mark.parametrize("name", ["ts-nvae", "nvae"])
def test_the_transition_kl_is_of_the_next_frames_and_each_frame_is_encoded_once(name):
    """KL(q(x_{t+1}|I_{t+1}) ‖ prior) takes frames 1..H of the posterior the loss already has: the same value
    as encoding those frames on their own, and the encoder sees the batch's B x (H+1) images once."""
    dataset = synthetic_dataset(episodes=2, steps=4)
    torch.manual_seed(0)
    model = models.build(name)
    model.fit_normaliser(dataset.tactile)
    batch = model.batch(dataset.camera, dataset.action, dataset.tactile)
    seen = []
    hook = model.camera_encoder.register_forward_hook(lambda module, inputs, output: seen.append(len(inputs[0])))
    with torch.no_grad():
        posterior = model.camera_posterior_of(batch.camera)
        prior_mean = transition_mean(posterior[0][:, :-1], batch.action, model.config.dt)
        noise = transition_noise(model, batch, torch.Generator().manual_seed(0))
        terms = model.transition_terms(batch.camera, posterior, prior_mean, 0.5, noise)
        mean_next, std_next = model.camera_posterior_of(batch.camera[:, 1:])
        seen.clear()
        model.loss(batch, torch.Generator().manual_seed(0))
    hook.remove()
    expected = gaussian_kl(mean_next, std_next, prior_mean, torch.full_like(prior_mean, 0.5)).sum((1, 2)).mean()
    torch.testing.assert_close(terms["kl"], expected)
    assert seen == [batch.camera.shape[0] * batch.camera.shape[1]], seen


def _fixed_loss(model, batch) -> float:
    with torch.no_grad():
        return float(model.loss(batch, torch.Generator().manual_seed(123))[0])


def _likelihood_floor(model, batch) -> float:
    """The loss's part that no model can remove: the Gaussian likelihoods' constants, for the images decoded."""
    c = model.config
    per_value = 0.5 * math.log(2 * math.pi) + math.log(c.sigma_image)
    floor = batch.action.shape[1] * batch.camera[0, 0].numel() * per_value  # −log p(I_{t+1}|x_{t+1}), t = 0..H−1
    if c.tactile:
        floor += batch.camera[0, 0].numel() * per_value  # −log p(I_g|x_g)
        floor += batch.tactile[0].numel() * (0.5 * math.log(2 * math.pi) + math.log(c.sigma_tactile))  # −log p(I_z|z)
    return floor


@pytest.mark.parametrize("name", list(models.VARIANTS))
def test_each_variant_trains_and_its_loss_falls(name, tmp_path):
    dataset = synthetic_dataset(episodes=2, steps=4)
    torch.manual_seed(0)  # the initial weights train() starts from with seed 0
    before = models.build(name)
    before.fit_normaliser(dataset.tactile)
    batch = before.batch(dataset.camera, dataset.action, dataset.tactile)
    floor = _likelihood_floor(before, batch)
    initial = _fixed_loss(before, batch) - floor
    train.train(models.variant(name), train.TrainConfig(steps=50, seed=0, **QUICK), dataset, tmp_path, progress=False)
    trained = train.load_model(tmp_path, device="cpu")
    final = _fixed_loss(trained, trained.batch(dataset.camera, dataset.action, dataset.tactile)) - floor
    assert 0 < final < 0.7 * initial, (initial, final)


@pytest.mark.parametrize("encoder, family", [("keypoints", KeypointEncoder), ("conv", ConvEncoder)])
def test_each_camera_encoder_trains_and_reloads_as_itself(encoder, family, tmp_path):
    dataset = synthetic_dataset(episodes=2, steps=4)
    config = models.variant("ts-nvae", camera_encoder=encoder)
    train.train(config, train.TrainConfig(steps=2, **QUICK), dataset, tmp_path, progress=False)
    model = train.load_model(tmp_path, device="cpu")
    assert type(model.camera_encoder) is family and model.config.camera_encoder == encoder
    assert model.camera_posterior_of(model.camera_tensor(dataset.camera[0]))[0].shape == (5, 2)


def test_the_tactile_encoder_takes_depth_or_rgb(tmp_path):
    for kind in ("depth", "rgb"):
        dataset = synthetic_dataset(tactile=kind)
        train.train(models.variant("ts-nvae"), train.TrainConfig(steps=1, **QUICK), dataset, tmp_path / kind,
                    progress=False)
        model = train.load_model(tmp_path / kind, device="cpu")
        assert model.config.tactile_channels == (1 if kind == "depth" else 3)
        image = model.tactile_tensor(dataset.tactile)
        assert image.shape == (3, model.config.tactile_channels, 64, 64)
        assert float(image.min()) >= 0.0 and float(image.max()) <= 1.0 and float(image.max()) > 0.5


def test_a_tactile_variant_without_tactile_images_fails_clearly(tmp_path):
    with pytest.raises(DataShapeError, match="needs tactile images"):
        train.train(models.variant("ts-nvae"), train.TrainConfig(steps=1, **QUICK), synthetic_dataset(tactile=None),
                    tmp_path, progress=False)
    train.train(models.variant("nvae"), train.TrainConfig(steps=1, **QUICK), synthetic_dataset(tactile=None),
                tmp_path / "nvae", progress=False)  # a camera-only variant does not need them


@pytest.mark.parametrize("field, bad, message", [
    ("camera", lambda d: d.camera[:, :, :32, :32], "expected \\(3, 6, 64, 64, 3\\) uint8"),
    ("camera", lambda d: d.camera[:, :-1], "expected \\(3, 6, 64, 64, 3\\)"),
    ("camera", lambda d: d.camera.astype(np.float32), "dtype float32"),
    ("action", lambda d: d.action[..., :1], "expected \\(episodes, steps, 2\\)"),
    ("tactile", lambda d: d.tactile[:2], "'tactile' has shape \\(2, 64, 64\\)"),
])
def test_wrong_shapes_fail_clearly(field, bad, message, tmp_path):
    dataset = synthetic_dataset()
    setattr(dataset, field, bad(dataset))
    with pytest.raises(DataShapeError, match=message):
        train.train(models.variant("ts-nvae"), train.TrainConfig(steps=1, **QUICK), dataset, tmp_path, progress=False)


def test_a_depth_model_refuses_rgb_tactile_images():
    model = models.build("ts-nvae")
    with pytest.raises(DataShapeError, match="tactile_channels=3"):
        model.tactile_tensor(np.zeros((2, 64, 64, 3), np.uint8))


def _fit_head(linear_skip: bool, seed: int = 0) -> tuple[float, float]:
    """A GaussianHead's mean fitted to a linear map of 30 points on a 3-d sheet in 64-d (like the tactile
    features, which three grasp parameters drive); returns its RMS error at the start and on 70 new points."""
    g = torch.Generator().manual_seed(seed)
    sheet, w = torch.randn(3, 64, generator=g), torch.randn(64, 2, generator=g) / 8
    x_train, x_val = torch.randn(30, 3, generator=g) @ sheet, torch.randn(70, 3, generator=g) @ sheet
    torch.manual_seed(seed)
    head = GaussianHead(64, 2, linear_skip=linear_skip)
    rms = lambda x: ((head(x)[0] - x @ w) ** 2).mean().sqrt().item()
    with torch.no_grad():
        start = rms(x_val)
    optimiser = torch.optim.Adam(head.parameters(), lr=3e-3)
    for _ in range(500):
        optimiser.zero_grad()
        ((head(x_train)[0] - x_train @ w) ** 2).mean().backward()
        optimiser.step()
    with torch.no_grad():
        return start, rms(x_val)


def test_the_linear_skip_starts_as_the_plain_head_and_generalises_a_linear_map_better():
    plain_start, plain = _fit_head(False)
    skip_start, skip = _fit_head(True)
    assert skip_start == pytest.approx(plain_start, rel=1e-6)  # the skip starts at zero: same model at step 0
    assert skip < 0.5 * plain


@pytest.mark.parametrize("dilations, field", [((1, 1), 13), ((1, 2, 4), 33)])
def test_a_keypoint_map_sees_its_receptive_field_and_no_further(dilations, field):
    """A pixel changes a keypoint map's value at its centre only within the stated field (the hub's ports are
    ~10 px apart)."""
    torch.manual_seed(0)
    encoder = KeypointEncoder(3, 64, dilations=dilations)
    assert encoder.field_px == field
    image = torch.zeros(1, 3, 64, 64, requires_grad=True)
    encoder.net(image)[0, :, 16, 16].sum().backward()  # map pixel (16, 16) sits over image pixels 32..33
    rows = image.grad.abs().sum((0, 1, 3)).nonzero().flatten()
    assert rows.max() - rows.min() + 1 == field


def test_the_full_pose_latent_has_the_yaw_in_its_own_unit_and_one_transition_std():
    config = models.variant("ts-nvae-pose")
    assert config.latent_dim == 3 and config.axis_units[:2] == (0.01, 0.01)
    assert config.axis_units[2] == pytest.approx(0.32)  # 100 σ_θ: σ_θ is 0.01 internal units, as σ_x is
    assert config.sigma_theta / config.axis_units[2] == pytest.approx(config.sigma_x / config.axis_units[0])
    assert config.internal_sigma_g == pytest.approx((0.15, 0.15, math.radians(10) / 0.32))
    model = models.build(config)
    pose = np.array([0.012, -0.02, math.radians(30)])
    np.testing.assert_allclose(model.to_internal(pose), [1.2, -2.0, math.radians(30) / 0.32])
    np.testing.assert_allclose(model.to_metres(model.to_internal(torch.tensor(pose))).numpy(), pose, rtol=1e-15)
    start = model.tactile_branch.insertion.mlp.net[-1].bias[3:].exp()  # p(x_g|z)'s std starts at the prior's
    np.testing.assert_allclose(start.detach().numpy(), config.internal_sigma_g, rtol=1e-6)
    zero, spread = torch.zeros(1, 3), torch.tensor([config.internal_sigma_g])
    assert float(additional_kl(zero, spread, zero, spread, config.internal_sigma_g)) == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="latent_dim=4"):
        models.variant("ts-nvae", latent_dim=4)


def test_the_full_pose_insertion_turns_the_grasp_offset_with_its_yaw():
    """p(x_g|z) with ``rigid_insertion``: X, Y = p_0 + R(θ_g) v, θ_g and v the head's outputs."""
    branch = models.build("ts-nvae-pose", rigid_insertion=True).tactile_branch
    assert models.build("ts-nvae", rigid_insertion=True).tactile_branch.pivot is None  # no yaw, nothing to turn
    assert models.build("ts-nvae-pose").tactile_branch.pivot is None
    z = torch.randn(5, branch.config.z_dim, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        branch.pivot.copy_(torch.tensor([0.3, -0.2]))
        raw, raw_std = branch.insertion(z)
        mean, std = branch.insertion_of(z)
    turn = raw[:, 2].numpy() * branch.config.axis_units[2]  # internal yaw units to radians
    expected = np.stack([0.3 + np.cos(turn) * raw[:, 0].numpy() - np.sin(turn) * raw[:, 1].numpy(),
                         -0.2 + np.sin(turn) * raw[:, 0].numpy() + np.cos(turn) * raw[:, 1].numpy()], 1)
    np.testing.assert_allclose(mean[:, :2].numpy(), expected, rtol=1e-5, atol=1e-6)
    assert torch.equal(mean[:, 2], raw[:, 2]) and torch.equal(std, raw_std)


def test_the_full_pose_camera_turns_its_view_of_the_plane_with_its_yaw():
    """q(x|I) with ``rigid_camera``: X, Y = o + R(θ) v, θ the latent yaw, v the head's X and Y, o the origin's."""
    model = models.build("ts-nvae-pose", rigid_camera=True)
    images = torch.rand(4, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        model.latent_origin.copy_(torch.tensor([0.4, -0.1, 0.5]))
        raw, raw_std = model.camera_posterior(model.camera_encoder(model.camera_view(images)))
        mean, std = model.camera_posterior_of(images)
    turn = (raw[:, 2] + 0.5).numpy() * model.config.axis_units[2]
    expected = np.stack([0.4 + np.cos(turn) * raw[:, 0].numpy() - np.sin(turn) * raw[:, 1].numpy(),
                         -0.1 + np.sin(turn) * raw[:, 0].numpy() + np.cos(turn) * raw[:, 1].numpy()], 1)
    np.testing.assert_allclose(mean[:, :2].numpy(), expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(mean[:, 2].numpy(), raw[:, 2].numpy() + 0.5, rtol=1e-6)
    assert torch.equal(std, raw_std)
    plain = models.build("ts-nvae", rigid_camera=True)  # no yaw, nothing to turn
    with torch.no_grad():
        assert torch.equal(plain.camera_posterior_of(images)[0],
                           plain.camera_posterior(plain.camera_encoder(plain.camera_view(images)))[0])


def test_tactile_keypoints_sit_beside_the_block_means():
    """``tactile_keypoints``: the branch reads the standardised block means and K keypoints (2K features)."""
    branch = models.build("ts-nvae-pose", tactile_channels=3, tactile_keypoints=4).tactile_branch
    images = torch.rand(5, 3, 64, 64, generator=torch.Generator().manual_seed(1))
    branch.encoder.fit(images)
    with torch.no_grad():
        features = branch.encoder(images)
    assert features.shape == (5, 192 + 8) and branch.posterior.mlp.net[0].in_features == 200
    np.testing.assert_allclose(features[:, :192].mean(0).numpy(), 0.0, atol=1e-5)  # the block means, standardised
    assert features[:, 192:].abs().max() <= 32.0  # keypoints in [-1, 1], a unit about a pixel
    assert isinstance(models.build("ts-nvae-pose").tactile_branch.encoder, PooledEncoder)
    with pytest.raises(ValueError, match="tactile_keypoints=-1"):
        models.variant("ts-nvae-pose", tactile_keypoints=-1)


def test_ts_nvae_pose_trains_on_full_pose_data_and_reports_each_axis(tmp_path):
    from tsnvae_lite import data
    from tsnvae_lite.sim import CellConfig

    dataset = data.collect(CellConfig.full_pose(episodes=2, steps=3, seed=5), progress=False)
    result = train.train(models.variant("ts-nvae-pose"), train.TrainConfig(steps=6, seed=0, **QUICK), dataset, tmp_path,
                         validation=dataset, progress=False)
    assert len(result["r"]) == len(result["slope"]) == 3 and len(result["xg_error_axes"]) == 3
    assert len(result["goal_reading_rmse_mm"]) == 3 and result["xg_error_mm"] > 0
    model = train.load_model(tmp_path, device="cpu")
    assert model.encode(dataset.camera[:1, :2]).shape == (1, 2, 3)
    with pytest.raises(ValueError, match="variant ts-nvae-pose has a 3-D latent.*the paper's protocol"):
        model.batch(*(synthetic_dataset(episodes=1, steps=2).camera, np.zeros((1, 2, 2))))


def test_shifted_sequences_move_whole_walks_and_blank_what_a_real_view_blanks():
    dataset = synthetic_dataset(episodes=2, steps=4)
    camera = np.maximum(dataset.camera, 1)
    camera[..., 20:30, 24:40, :] = 0  # the robot's pixels: black in every frame
    blank = (camera == 0).all(-1).all((0, 1))
    model = models.build("ts-nvae", camera_shift=3, camera_warp=0.0)
    model.fit_normaliser(dataset.tactile, camera)
    keep = model.camera_keep.bool().numpy()
    grown = np.zeros_like(blank)
    for du in range(-3, 4):
        for dv in range(-3, 4):
            grown |= np.roll(np.pad(blank, 3), (dv, du), (0, 1))[3:-3, 3:-3]
    assert blank.any() and np.array_equal(keep, ~grown)
    images = model.camera_tensor(camera)
    shifted = model.shifted_sequences(images, torch.Generator().manual_seed(0))
    assert shifted.shape == images.shape
    for sequence, original in zip(shifted, images, strict=True):  # one translation for every frame of a walk
        found = {(du, dv) for du in range(-3, 4) for dv in range(-3, 4)
                 if torch.equal(sequence[:, :, 8:56, 8:56], original[:, :, 8 + dv:56 + dv, 8 + du:56 + du])}
        assert len(found) == 1
    kept = torch.as_tensor(keep.ravel())
    for view in model.camera_view(shifted), model.camera_view(images):
        pixels = view.amax(-3).flatten(-2)  # brightest channel of each pixel
        assert (pixels[..., ~kept] == 0).all()
        assert (pixels[..., kept] > 0).all()  # no black pixel of the robot's moved into the kept view
    model.train()
    loss, terms = model.loss(model.batch(camera, dataset.action, dataset.tactile), torch.Generator().manual_seed(0))
    assert torch.isfinite(loss) and {"nll", "kl", "g_kl"} <= set(terms)
    with pytest.raises(ValueError, match="camera_shift=9 px"):
        models.variant("ts-nvae", camera_shift=9, camera_warp=0.0)


def test_warped_sequences_move_whole_walks_and_blank_what_a_real_view_blanks():
    dataset = synthetic_dataset(episodes=3, steps=4)
    camera = np.maximum(dataset.camera, 1)
    camera[..., 20:30, 24:40, :] = 0  # the robot's pixels: black in every frame
    motion = np.zeros((2, 3, 3))
    motion[0, 0, 2], motion[0, 2, 0], motion[1, 1, 2] = -400.0, 2.0, -300.0  # px per m, a little perspective
    model = models.build("ts-nvae", camera_warp=0.006)
    with pytest.raises(ValueError, match="camera_warp=0.006 needs the cell's camera_motion"):
        model.fit_normaliser(dataset.tactile, camera)
    model.fit_normaliser(dataset.tactile, camera, motion)
    keep = model.camera_keep.bool()
    blank = torch.as_tensor((camera == 0).all(-1).all((0, 1)))
    assert blank.any() and not (keep & blank).any() and (~keep & ~blank).any()  # grown around the robot
    images = model.camera_tensor(camera)
    moves = model.warp_moves(len(images), torch.Generator().manual_seed(0), images.device)
    assert moves.shape == (3, 2) and moves.abs().max() <= 0.006 and moves.abs().min() > 0
    warped = model.warped_sequences(images, moves)
    assert warped.shape == images.shape and not torch.equal(warped, images)
    backwards = model.warped_sequences(images.flip(1), moves)
    assert torch.equal(backwards, warped.flip(1))  # one homography for every frame of a walk
    for view in model.camera_view(warped), model.camera_view(images):
        pixels = view.amax(-3)  # brightest channel of each pixel
        assert (pixels[..., ~keep] == 0).all()
        assert (pixels[..., keep] > 0).all()  # no black pixel of the robot's moved into the kept view
    model.train()
    loss, terms = model.loss(model.batch(camera, dataset.action, dataset.tactile), torch.Generator().manual_seed(0))
    assert torch.isfinite(loss) and {"nll", "kl", "g_kl"} <= set(terms)
    reloaded = models.build("ts-nvae", camera_warp=0.006)
    reloaded.load_state_dict(model.state_dict())  # the motion and the view are kept with the weights
    assert (torch.equal(reloaded.camera_motion, model.camera_motion)
            and torch.equal(reloaded.camera_keep, model.camera_keep))
    for settings, message in (({"camera_warp": 0.02}, "camera_warp=0.02 m: 0 .off. up to 0.01 m"),
                              ({"camera_warp": 0.005, "camera_shift": 2}, "choose one way"),
                              ({"camera_warp": -0.001}, "camera_warp=-0.001 m")):
        with pytest.raises(ValueError, match=message):
            models.variant("ts-nvae", **settings)
    with pytest.raises(ValueError, match="warp_kl=True needs the paper's X/Y latent"):
        models.variant("ts-nvae-pose", camera_warp=0.005, warp_kl=True)


def test_the_camera_head_alone_can_be_widened():
    model = models.build("ts-nvae-pose", camera_hidden=64)
    assert model.camera_posterior.mlp.net[0].out_features == 64
    assert model.tactile_branch.insertion.mlp.net[0].out_features == 16  # every other head keeps the paper's 16
    assert models.build("ts-nvae", camera_hidden=0).camera_posterior.mlp.net[0].out_features == 16  # 0: as hidden
    with pytest.raises(ValueError, match="camera_hidden=-1"):
        models.variant("ts-nvae", camera_hidden=-1)


def test_replicated_padding_leaves_a_uniform_view_without_an_edge_for_the_keypoints_to_find():
    grey = torch.full((1, 3, 64, 64), 0.5)
    for padding, flat in (("zeros", False), ("replicate", True)):
        torch.manual_seed(0)
        encoder = models.build("ts-nvae", keypoint_padding=padding).camera_encoder
        maps = encoder.net(grey)
        assert torch.allclose(maps, maps[..., :1, :1].expand_as(maps), atol=1e-6) == flat  # zeros: the border differs
        # a flat map's soft-argmax: the centre
        assert torch.allclose(encoder(grey), torch.zeros(1, 32), atol=1e-5) == flat
    with pytest.raises(ValueError, match="keypoint_padding='reflect'"):
        models.variant("ts-nvae", keypoint_padding="reflect")


def test_table_one_widens_the_camera_and_repeats_its_border_where_the_lessons_keep_the_papers():
    from tsnvae_lite.teaching import lessons, small_model

    for name in ("ts-nvae", "nvae", "ts-nvae-noaddkl"):
        assert models.build(name).camera_posterior.mlp.net[0].out_features == 64
        assert models.build(name).camera_encoder.net[0].padding_mode == "replicate"
    paper = [models.variant(variant, **settings)
             for runs in lessons.WORLD_MODELS.values() for _, variant, settings in runs]
    for config in paper + [small_model.model_config()]:
        model = models.build(config)
        assert model.camera_posterior.mlp.net[0].out_features == 16, config.variant
        assert {layer.padding_mode for layer in model.camera_encoder.net if hasattr(layer, "padding_mode")} == {"zeros"}


def test_a_turning_camera_sees_one_move_of_the_walk_turned_back_by_the_yaw_since_its_first_frame():
    model = models.build("ts-nvae-pose", camera_warp=0.006)
    moves = model.warp_moves(500, torch.Generator().manual_seed(0), torch.device("cpu"))
    radius = moves.norm(dim=1)
    assert radius.max() <= 0.006 and (radius > 0.0045).float().mean() > 0.3  # a disc, not its centre only
    rate = math.radians(20) / model.config.dt  # rad/s: 20 deg a step
    action = model.to_internal(torch.tensor([[[0.0, 0.0, rate]] * 3, [[0.01, 0.0, 0.0]] * 3], dtype=torch.float64))
    turned = model.turned_moves(torch.tensor([[0.004, 0.0], [0.001, -0.002]], dtype=torch.float64), action.float())
    assert turned.shape == (2, 4, 2)
    for k in range(4):  # R_z(yaw)ᵀ (4, 0) mm: (4 cos, -4 sin) mm
        angle = math.radians(20 * k)
        np.testing.assert_allclose(turned[0, k].numpy(), [0.004 * math.cos(angle), -0.004 * math.sin(angle)], rtol=1e-6)
    np.testing.assert_allclose(turned[1].numpy(), [[0.001, -0.002]] * 4, rtol=1e-6)  # no yaw rate, no turn
    dataset = synthetic_dataset(episodes=2, steps=3)
    images = model.camera_tensor(np.maximum(dataset.camera, 1))
    model.camera_motion.copy_(torch.tensor([[[0, 0, -400.0], [0, 0, 0], [2.0, 0, 0]],
                                            [[0, 0, 0], [0, 0, -300.0], [0, 0, 0]]]))
    each = model.warped_sequences(images, turned)
    for k in range(4):  # frame k through its own move, as a one-move walk of that frame alone
        assert torch.allclose(each[:, k], model.warped_sequences(images[:, k:k + 1], turned[:, k])[:, 0], atol=1e-6)


def test_the_warp_kl_places_a_moved_walk_at_its_move_and_needs_the_warp():
    from tsnvae_lite.models.tsnvae import warp_kl

    with pytest.raises(ValueError, match="warp_kl=True needs camera_warp"):
        models.variant("ts-nvae", warp_kl=True, camera_warp=0.0)
    model = models.build("ts-nvae", camera_warp=0.006, warp_kl=True)
    dataset = synthetic_dataset(episodes=4, steps=3)
    walks = model.camera_tensor(dataset.camera)
    moves = torch.tensor([[0.006, 0.0], [-0.004, 0.002], [0.0, -0.006], [0.003, 0.003]], dtype=torch.float64)
    mean, std = model.camera_posterior_of(walks)
    sigma = torch.full_like(std, model.config.sigma_x / model.unit)
    with torch.no_grad():
        placed, unplaced = (mean + model.to_internal(moves)[:, None].float(), sigma), (mean, sigma)
        at_move, not_moved = (warp_kl(model, walks, moves, posterior, torch.Generator().manual_seed(0))
                              for posterior in (placed, unplaced))
    assert at_move < 0.02 * not_moved  # 3 to 6 mm off is thousands of nats at σ_x = 0.1 mm
    model.fit_normaliser(None, np.asarray(dataset.camera), np.zeros((2, 3, 3)))
    model.train()
    _, terms = model.loss(model.batch(dataset.camera, dataset.action, dataset.tactile),
                          torch.Generator().manual_seed(0))
    assert "warp_kl" in terms and torch.isfinite(terms["warp_kl"])


def test_the_walk_kl_is_zero_on_a_walk_that_follows_the_actions_and_grows_with_a_wrong_scale():
    from tsnvae_lite.models.tsnvae import walk_kl

    g = torch.Generator().manual_seed(0)
    action = torch.rand(3, 20, 2, generator=g, dtype=torch.float64) - 0.5
    walk = torch.cat([torch.zeros(3, 1, 2, dtype=torch.float64), 0.5 * action.cumsum(1)], 1) + 1.0
    std = torch.full_like(walk, 0.01)
    assert walk_kl(walk, (walk, std), action, 0.5, 0.01).abs() < 1e-9
    scaled = 1.0 + 1.01 * (walk - 1.0)  # a latent 1% too long
    expected = sum(((scaled[:, t + k] - scaled[:, t] - (walk[:, t + k] - walk[:, t])) ** 2).sum(-1)
                   / (2 * k * 0.01 ** 2) for k in range(2, 21) for t in range(21 - k)).mean()
    assert torch.allclose(walk_kl(scaled, (scaled, std), action, 0.5, 0.01), expected)
    one_step = sum(((scaled[:, t + 1] - scaled[:, t] - (walk[:, t + 1] - walk[:, t])) ** 2).sum(-1) / (2 * 0.01 ** 2)
                   for t in range(20)).mean()
    assert expected > 5 * one_step  # the walk notices the scale where one step barely does

"""Latent metrics: r, slope and the insertion-position error, against the simulator's truth."""

from __future__ import annotations

import numpy as np
import pytest

from tsnvae_lite import latent_metrics


def test_fit_axes_recovers_a_known_line():
    rng = np.random.default_rng(0)
    position = rng.uniform(-0.02, 0.02, size=(5, 7, 2))
    latent = np.stack([2.0 * position[..., 0] + 0.1, -position[..., 1]], axis=-1)
    r, slope, intercept = latent_metrics.fit_axes(latent, position)
    assert np.allclose(r, [1.0, -1.0]) and np.allclose(slope, [2.0, -1.0]) and np.allclose(intercept, [0.1, 0.0])


def test_insertion_error_is_measured_through_the_fitted_line():
    position = np.linspace(-0.01, 0.01, 12).reshape(2, 3, 2)
    evaluation = latent_metrics.Evaluation(latent=0.5 * position + 0.2, position=position,
                                    insertion_true=np.array([[0.001, 0.0], [0.0, 0.0]]),
                                    insertion_latent=np.array([[0.2005 + 0.0005, 0.2], [0.2, 0.2]]),
                                    r=[1.0, 1.0], slope=[0.5, 0.5], intercept=[0.2, 0.2])
    assert np.allclose(evaluation.xg_errors_mm, [1.0, 0.0])  # 1 mm too far along X in the first episode
    assert evaluation.position_rmse_mm == pytest.approx(0.0, abs=1e-9)


def test_goal_split_separates_the_camera_from_the_tactile_branch():
    position = np.linspace(-0.01, 0.01, 12).reshape(2, 3, 2)
    latent = position.copy()
    latent[0, 0, 0] += 0.0004  # the camera reads episode 0's goal image 0.4 mm too far in X
    insertion_true = position[:, 0]
    evaluation = latent_metrics.Evaluation(latent=latent, position=position, insertion_true=insertion_true,
                                    insertion_latent=latent[:, 0] + [[0.0, 0.0], [0.0, 0.001]],  # 1 mm off in Y, ep. 1
                                    r=[1.0, 1.0], slope=[1.0, 1.0], intercept=[0.0, 0.0])
    split = evaluation.goal_split_mm()
    assert np.allclose(split["goal_reading"], [0.4 / np.sqrt(2), 0.0])
    assert np.allclose(split["xg_vs_reading"], [0.0, 1.0 / np.sqrt(2)])  # the camera's 0.4 mm is shared, so not here


def test_r_near_the_insertion_pose_leaves_out_the_far_frames():
    rng = np.random.default_rng(0)
    position = np.stack([rng.uniform(-0.02, 0.02, (8, 10)), rng.uniform(-0.02, 0.02, (8, 10)),
                         rng.uniform(-0.3, 0.3, (8, 10))], -1)
    near = (np.abs(position[..., :2]) <= 0.01).all(-1) & (np.abs(position[..., 2]) <= 0.17)
    latent = position + np.where(near, 0.0, 0.005)[..., None] * rng.standard_normal(position.shape)  # far: read badly
    evaluation = latent_metrics.Evaluation(latent, position, np.zeros((8, 3)), None, [0.0] * 3, [1.0] * 3, [0.0] * 3)
    r, share = evaluation.r_near_insertion(0.01, 0.17)
    assert near.sum() >= 3 and share == near.mean() and np.allclose(r, 1.0)
    assert latent_metrics.fit_axes(latent, position)[0][0] < 0.99  # over every frame the far ones count
    assert evaluation.r_near_insertion(0.01)[1] > share  # without a yaw range the far yaws count as near
    with pytest.raises(ValueError, match="widen the range"):
        evaluation.r_near_insertion(1e-6)

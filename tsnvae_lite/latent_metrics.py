"""How good is a learned latent space? Measured on held-out episodes against the simulator's truth.

The true positions (the data file's ``eval_`` keys) are used here and only here; training never sees them.
- ``r``, ``slope``: per latent axis, the Pearson correlation and the least-squares slope of the
  latent (posterior mean, m) against the true TCP position along the same axis (m/m). TS-NVAE's
  latent should be the Cartesian space itself: r = 1 and slope = 1 on both axes. A sign flip
  shows as r = −1, swapped axes as r near 0.
- ``xg_error_mm``: the insertion-position error |E[p(x_g|z)] − x_g| (mm, Euclidean, mean over the
  episodes). The latent's origin is arbitrary (only differences are tied to the actions), and
  proportional control u = α(x_g − x_t) stops where the *encoder* reads E[p(x_g|z)]; so the
  prediction is taken back to the robot's frame through the inverse of the fitted line
  latent = slope · true + intercept, and compared with the true insertion position there. That is
  the positioning error a perfect controller in this latent space would make. In full pose (x, y,
  yaw) millimetre figures are of X and Y; ``xg_error_axes`` gives each axis (mm, mm, deg).
- ``r_near_insertion``: r over the frames near their episode's insertion pose, where the controller works.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Evaluation:
    """Latents and truths of a validation set, and what is measured from them (metres unless named)."""

    latent: np.ndarray  # (N, H+1, D) E[q(x|I)]
    position: np.ndarray  # (N, H+1, D) true TCP position
    insertion_true: np.ndarray  # (N, D) true insertion position x_g
    insertion_latent: np.ndarray | None  # (N, D) E[p(x_g|z)], None without a tactile branch
    r: list[float]
    slope: list[float]
    intercept: list[float]

    @property
    def insertion_estimate(self) -> np.ndarray | None:
        """E[p(x_g|z)] taken back to the robot's frame through the fitted lines (m), or None."""
        if self.insertion_latent is None:
            return None
        return (self.insertion_latent - np.asarray(self.intercept)) / np.asarray(self.slope)

    @property
    def scale(self) -> np.ndarray:
        """Per axis, metres to millimetres (X, Y) and radians to degrees (yaw)."""
        return np.array([1e3, 1e3, 180 / np.pi][: self.position.shape[-1]])

    @property
    def xg_errors_mm(self) -> np.ndarray | None:
        """|E[p(x_g|z)] − x_g| in the plane (X and Y), mm, an episode."""
        if self.insertion_latent is None:
            return None
        return insertion_errors_mm(self.insertion_latent, self.insertion_true, self.slope, self.intercept)

    @property
    def reading(self) -> np.ndarray:
        """The encoder's reading of every frame taken back to the robot's frame through the fitted lines (m)."""
        return (self.latent - np.asarray(self.intercept)) / np.asarray(self.slope)

    @property
    def position_rmse_mm(self) -> float:
        """RMS distance of the encoder's reading, through the fitted lines, from the true positions (mm, X and Y)."""
        return float(np.sqrt(np.mean(np.sum(((self.reading - self.position)[..., :2]) ** 2, axis=-1))) * 1e3)

    def r_near_insertion(self, xy_range: float, yaw_range: float | None = None) -> tuple[list[float], float]:
        """r per axis over the frames within ± ``xy_range`` (m) in X and Y, and in full pose ± ``yaw_range``
        (rad) in yaw, of their episode's insertion pose, and the share of frames that are. The controller
        works there; far out, the socket can leave the camera's view."""
        off = np.abs(self.position - self.insertion_true[:, None])
        near = (off[..., :2] <= xy_range).all(-1)
        if off.shape[-1] == 3 and yaw_range is not None:
            near &= off[..., 2] <= yaw_range
        if near.sum() < 3:
            raise ValueError(f"{int(near.sum())} frames lie within ±{xy_range} m of their insertion pose: widen the "
                             f"range or give more validation episodes.")
        return fit_axes(self.latent[near], self.position[near])[0], float(near.mean())

    def goal_split_mm(self) -> dict[str, list[float]] | None:
        """The insertion-position error split in two, RMS per axis (mm), or None without a tactile branch.

        Each episode starts at its insertion position, so frame 0 is the goal image I_g:
        ``goal_reading`` is the camera's error there (reading of I_g against the true TCP), and
        ``xg_vs_reading`` the tactile branch's disagreement with it (E[p(x_g|z)] against that
        reading), which is where proportional control stops short of the socket: the camera's own
        error at the goal is shared by x_g (p(x_g|z) learns q(x_g|I_g)) and largely cancels.
        """
        estimate = self.insertion_estimate
        if estimate is None:
            return None
        rms = lambda error: (np.sqrt(np.mean(error ** 2, axis=0)) * self.scale).tolist()
        at_goal = self.reading[:, 0]
        return {"goal_reading": rms(at_goal - self.position[:, 0]), "xg_vs_reading": rms(estimate - at_goal)}

    def summary(self) -> dict:
        errors = self.xg_errors_mm
        split = self.goal_split_mm() or {}
        return {"r": self.r, "slope": self.slope, "intercept_m": self.intercept,
                "xg_error_mm": None if errors is None else float(errors.mean()),
                "xg_error_mm_max": None if errors is None else float(errors.max()),
                "goal_reading_rmse_mm": split.get("goal_reading"), "xg_vs_reading_rmse_mm": split.get("xg_vs_reading"),
                "position_rmse_mm": self.position_rmse_mm, "episodes": int(self.position.shape[0]),
                **({} if self.position.shape[-1] == 2 or errors is None else {"xg_error_axes": (
                    np.abs(self.insertion_estimate - self.insertion_true).mean(0) * self.scale).tolist()})}


def insertion_errors_mm(insertion_latent: np.ndarray, insertion_true: np.ndarray, slope: list[float],
                        intercept: list[float]) -> np.ndarray:
    """The insertion-position error of each episode (N,), mm: the predicted latent x_g (N, D) taken back to the
    robot's frame through the fitted lines latent = slope · true + intercept, its distance in the plane (X and Y)
    from the true insertion position (N, D), m."""
    estimate = (np.asarray(insertion_latent) - np.asarray(intercept)) / np.asarray(slope)
    return np.linalg.norm((estimate - np.asarray(insertion_true))[:, :2], axis=-1) * 1e3


def fit_axes(latent: np.ndarray, position: np.ndarray) -> tuple[list[float], list[float], list[float]]:
    """Per axis i: Pearson r and the line latent_i = slope · true_i + intercept over all frames."""
    z = latent.reshape(-1, latent.shape[-1])
    p = position.reshape(-1, position.shape[-1])
    r, slope, intercept = [], [], []
    for i in range(z.shape[1]):
        zc, pc = z[:, i] - z[:, i].mean(), p[:, i] - p[:, i].mean()
        denominator = np.sqrt((zc ** 2).sum() * (pc ** 2).sum())
        r.append(float((zc * pc).sum() / denominator) if denominator > 0 else 0.0)
        slope.append(float((zc * pc).sum() / (pc ** 2).sum()))
        intercept.append(float(z[:, i].mean() - slope[-1] * p[:, i].mean()))
    return r, slope, intercept


def evaluate(model, dataset) -> Evaluation:
    """Encode every validation frame and tactile image with ``model`` and measure it against the truth."""
    model.check_dimensions(np.shape(dataset.eval_position)[-1])
    was_training = model.training
    model.eval()
    try:
        latent = model.encode(dataset.camera)
        insertion = model.predict_insertion(dataset.tactile) if model.tactile_branch is not None else None
    finally:
        model.train(was_training)
    position = np.asarray(dataset.eval_position, dtype=np.float64)
    r, slope, intercept = fit_axes(latent, position)
    return Evaluation(latent, position, np.asarray(dataset.eval_insertion_position, dtype=np.float64),
                      insertion, r, slope, intercept)


def position_colours(position: np.ndarray) -> np.ndarray:
    """The paper's latent-figure colours for true positions (..., 2): hue red -> green with X, saturation with Y."""
    from matplotlib.colors import hsv_to_rgb

    p = position.reshape(-1, 2)
    span = np.ptp(p, axis=0)
    unit = (p - p.min(0)) / np.where(span > 0, span, 1.0)
    hsv = np.stack([unit[:, 0] / 3.0, 0.15 + 0.85 * unit[:, 1], np.full(len(p), 0.9)], axis=-1)
    return hsv_to_rgb(hsv)


def latent_figure(evaluations: dict[str, Evaluation], title: str = ""):
    """The paper's latent figure: per model, the latent map (top), latent vs true X and Y (below).

    In the map the axes are the latent's two dimensions (mm), each validation frame is a dot coloured
    by its true position (hue: X, saturation: Y), and blue stars are E[p(x_g|z)], the insertion
    positions read from the tactile images. Below, latent against true position with r and slope.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(evaluations), figsize=(3.2 * len(evaluations), 8.6), squeeze=False)
    for column, (name, e) in enumerate(evaluations.items()):
        latent = e.latent.reshape(-1, 2) * 1e3
        true = (e.position.reshape(-1, 2) - e.position.reshape(-1, 2).mean(0)) * 1e3
        top = axes[0, column]
        top.scatter(latent[:, 0], latent[:, 1], c=position_colours(e.position), s=4)
        if e.insertion_latent is not None:
            stars = e.insertion_latent * 1e3
            top.scatter(stars[:, 0], stars[:, 1], marker="*", c="blue", s=40, label="E[p(x_g|z)]")
            top.legend(loc="best", fontsize=7)
        top.set_title(name, fontsize=10)
        top.set_xlabel("latent 1 [mm]")
        top.set_ylabel("latent 2 [mm]")
        for row, axis in ((1, 0), (2, 1)):
            ax = axes[row, column]
            ax.scatter(true[:, axis], latent[:, axis], s=3, c="0.3")
            ax.set_xlabel(f"true {'XY'[axis]} - mean [mm]")
            ax.set_ylabel(f"latent {axis + 1} [mm]")
            ax.set_title(f"r = {e.r[axis]:.4f}, slope = {e.slope[axis]:.3f}", fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def axes_figure(evaluation: Evaluation, name: str = ""):
    """Latent against truth on each axis, for any latent size: X and Y in mm, the full pose's yaw in deg.

    Grey dots are the validation frames' E[q(x|I)]; blue stars E[p(x_g|z)] against the true insertion
    pose. Each panel's title has the axis's r and slope (latent units per true unit).
    """
    import matplotlib.pyplot as plt

    e = evaluation
    dims = e.latent.shape[-1]
    units = [(1e3, "mm")] * 2 + [(180 / np.pi, "deg")] * (dims - 2)
    fig, axes = plt.subplots(1, dims, figsize=(3.6 * dims, 3.4), squeeze=False)
    for axis, ax in enumerate(axes[0]):
        scale, unit = units[axis]
        true = e.position[..., axis].reshape(-1)
        centre = true.mean()
        ax.scatter((true - centre) * scale, e.latent[..., axis].reshape(-1) * scale, s=3, c="0.3", label="E[q(x|I)]")
        if e.insertion_latent is not None:
            ax.scatter((e.insertion_true[:, axis] - centre) * scale, e.insertion_latent[:, axis] * scale, marker="*",
                       c="blue", s=30, label="E[p(x_g|z)]")
        label = ("X", "Y", "yaw")[axis]
        ax.set_xlabel(f"true {label} - mean [{unit}]")
        ax.set_ylabel(f"latent {axis + 1} [{unit}]")
        ax.set_title(f"{label}: r = {e.r[axis]:.4f}, slope = {e.slope[axis]:.3f}", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    if name:
        fig.suptitle(name)
    fig.tight_layout()
    return fig

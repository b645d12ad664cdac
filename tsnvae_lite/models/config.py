"""The world models' settings, and the six world models of the paper's Table I by name.

Defaults are the paper's values ("Induce domain knowledge", "Training"); what the paper does not
say is marked "kit", and each kit choice that was measured has an entry in docs/experiments.md.
Lengths are in metres and times in seconds at this boundary; the arithmetic runs in
:attr:`ModelConfig.internal_unit`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from tsnvae_lite import methods, settings

TRANSITIONS = ("velocity", "newtonian")
CAMERA_ENCODERS = ("keypoints", "conv")
KEYPOINT_PADDINGS = ("zeros", "replicate")
MAX_CAMERA_WARP = 0.01  # m: camera_warp's largest move


@dataclass(frozen=True)
class ModelConfig:
    """One world model. ``variant`` is a label; the other fields say what it is."""

    variant: str = "ts-nvae"
    latent_dim: int = 2  # D: latent position and action dimensions, X and Y (the paper's x_t, u_t in R^D);
    #                      3 adds the yaw
    dt: float = 0.5  # Δt, s: the control period of the data (20 steps in 10 s)
    transition: str = "velocity"  # "velocity": u is a velocity, eq:transition_prior;
    #                               "newtonian": u an acceleration, eq:nvae_trans/eq:nvae_vt
    trainable_abc: bool = False  # NVAE/trainABC: A, B, C from networks f_A, f_B, f_C; else A = 0, B = 0, C = 1
    sigma_x: float = 1e-4  # σ_x, m: transition uncertainty, the UR5e's 0.1 mm repeatability
    #                        (σ = 1 for the NVAE baselines)
    tactile: bool = True  # the tactile branch q(z|I_z), p(I_z|z), p(x_g|z) and the loss L_z (eq:Lz)
    additional_kl: bool = True  # eq:additional_kl: KL of q(x_g|I_g) and p(x_g|z) to N(0, σ_g²)
    sigma_g: float = 1.5e-3  # σ_g, m: insertion-position (grasp pose) variation, ±3 mm = ±2 σ_g
    sigma_theta: float = 3.2e-3  # σ_θ, rad (D = 3): transition yaw uncertainty, σ_x over the UR5e's
    #                              31.5 mm flange radius
    sigma_theta_g: float = math.radians(10)  # σ_θg, rad (D = 3): grasp yaw variation, θ_g = ±20 deg = ±2 σ_θg
    rigid_insertion: bool = False  # kit (D = 3): p(x_g|z)'s X and Y turn with its yaw, a rigid grasp
    #                                (models/tactile.py)
    tactile_keypoints: int = 0  # kit: K keypoints beside the tactile block means; 0 = none
    #                             (networks.PooledKeypointEncoder)
    rigid_camera: bool = False  # kit (D = 3): q(x|I)'s X and Y turn with its yaw, the camera with the tool
    #                             (models/base.py)
    standard_normal_kl: bool = False  # NVAE's extra KL(q(x|I) ‖ N(0, 1)), σ = 1 m, on every frame
    z_dim: int = 8  # kit: dimensions of the tactile latent z (the paper does not say)
    hidden: int = 16  # units in each of the 2 hidden LeakyReLU layers of every MLP (paper)
    camera_hidden: int = 64  # kit: the same for q(x|I)'s head alone; 0 = hidden (docs/experiments.md#keypoint-padding)
    camera_encoder: str = "keypoints"  # kit: "keypoints" (networks.KeypointEncoder) or "conv" (networks.ConvEncoder)
    keypoint_dilations: tuple[int, ...] = (1, 2, 4)  # kit: the keypoint encoder's 3x3 convolutions
    keypoints: int = 16  # kit: K, the keypoint encoder's maps (2K features to the head)
    keypoint_padding: str = "replicate"  # kit: the keypoint encoder's convolutions pad by repeating the border
    #                                      pixels, "zeros" as a ResNet does (docs/experiments.md#keypoint-padding)
    walk_kl: bool = False  # kit: L_x adds the KLs of k-step walks, k ≥ 2 (docs/experiments.md#camera-shift):
    #                        the means' part, to eq:transition_prior's k-step marginals (tsnvae.walk_kl)
    camera_shift: int = 0  # kit, px: sequences moved up to this far; 0 = off (docs/experiments.md#camera-shift):
    #                        train on whole sequences translated, the view blanked around the robot's pixels
    camera_warp: float = 0.006  # kit, m: as camera_shift, but by view; 0 = off (docs/experiments.md#warp-with-decay):
    #                             each walk seen from up to this far off in X and Y (the view's plane homography)
    warp_kl: bool = False  # kit: a moved walk's move t as an eq:transition_prior step (docs/experiments.md#warp-anchor)
    #                        (one frame each drawn to N(x + t, σ_x²); tsnvae.warp_kl)
    linear_skip: bool = True  # kit: every Gaussian head's mean adds a linear map of its input (networks.GaussianHead)
    sigma_image: float = 1.0  # kit: σ_I of the Gaussian p(I|x), pixels in [0, 1] (docs/experiments.md#sigma-image)
    sigma_tactile: float = 1.0  # kit: σ of the Gaussian p(I_z|z) over normalised tactile values
    decoded_frames: int = 4  # kit: transitions a sequence whose image term is computed each step (0 = all H);
    #                          a uniform random subset, rescaled by H/k: the same objective in expectation,
    #                          1/5 of the decoder's cost
    camera_size: int = 64  # px, square camera image (paper: 224 px to a ResNet18; docs/experiments.md#camera-encoder)
    tactile_size: int = 64  # px, square tactile image (paper: 64)
    tactile_channels: int = 1  # 1: raw gel depth, float metres; 3: RGB tactile image, uint8
    tactile_depth_window: float = 0.01  # m: depths this far beyond the nearest gel point read as "no contact"
    unit: float = 0.0  # m per internal latent unit; 0 = automatic, see internal_unit

    def __post_init__(self) -> None:
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition={self.transition!r}: use one of {TRANSITIONS}.")
        if self.camera_encoder not in CAMERA_ENCODERS:
            raise ValueError(f"camera_encoder={self.camera_encoder!r}: use one of {CAMERA_ENCODERS}.")
        if self.latent_dim not in (2, 3):
            raise ValueError(f"latent_dim={self.latent_dim!r}: 2 (x, y: the paper's) or 3 (x, y, yaw: the full pose).")
        for name in ("dt", "sigma_x", "sigma_g", "sigma_theta", "sigma_theta_g", "sigma_image", "sigma_tactile",
                     "tactile_depth_window"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: it must be positive.")
        if self.camera_hidden < 0:
            raise ValueError(f"camera_hidden={self.camera_hidden!r}: 0 (as hidden) or a positive number of units.")
        if self.decoded_frames < 0:
            raise ValueError(f"decoded_frames={self.decoded_frames!r}: 0 (all) or a positive number of transitions.")
        if self.unit < 0:
            raise ValueError(f"unit={self.unit!r} m: give a positive unit, or 0 for the automatic one.")
        if not self.keypoint_dilations or any(not isinstance(d, int) or d < 1 for d in self.keypoint_dilations):
            raise ValueError(f"keypoint_dilations={self.keypoint_dilations!r}: give one or more positive integers, "
                             f"e.g. (1, 2, 4).")
        if not 0 <= self.camera_shift <= self.camera_size // 8:
            raise ValueError(f"camera_shift={self.camera_shift!r} px: 0 (off) up to {self.camera_size // 8} px "
                             f"for {self.camera_size} px images.")
        if self.keypoint_padding not in KEYPOINT_PADDINGS:
            raise ValueError(f"keypoint_padding={self.keypoint_padding!r}: use one of {KEYPOINT_PADDINGS}.")
        if self.tactile_keypoints < 0:
            raise ValueError(f"tactile_keypoints={self.tactile_keypoints!r}: 0 (the block means alone) or a positive "
                             f"number of keypoints.")
        if self.keypoints < 1:
            raise ValueError(f"keypoints={self.keypoints!r}: give at least 1 keypoint map (the kit's 16).")
        if self.tactile_channels not in (1, 3):
            raise ValueError(f"tactile_channels={self.tactile_channels!r}: 1 (gel depth) or 3 (RGB image).")
        if self.trainable_abc and self.transition != "newtonian":
            raise ValueError("trainable_abc=True needs transition='newtonian' (A, B, C belong to eq:nvae_vt).")
        if not 0 <= self.camera_warp <= MAX_CAMERA_WARP:  # also NaN
            raise ValueError(f"camera_warp={self.camera_warp!r} m: 0 (off) up to {MAX_CAMERA_WARP} m; further off, the "
                             f"blanked reach of the robot's pixels covers most of the view.")
        if self.camera_shift and self.camera_warp:
            raise ValueError(f"camera_shift={self.camera_shift!r} and camera_warp={self.camera_warp!r}: choose one way "
                             f"of moving the training walks; set the other to 0.")
        if self.warp_kl and not self.camera_warp:
            raise ValueError("warp_kl=True needs camera_warp > 0: it ties each warped walk to the move that warped it.")
        if self.warp_kl and self.latent_dim != 2:
            raise ValueError("warp_kl=True needs the paper's X/Y latent (latent_dim=2): with the yaw a moved walk's "
                             "move is known in its camera's frame, not in the latent's.")
        if (self.walk_kl or self.camera_shift or self.camera_warp) and self.transition != "velocity":
            raise ValueError(f"walk_kl={self.walk_kl!r}, camera_shift={self.camera_shift!r} and camera_warp="
                             f"{self.camera_warp!r} belong to TS-NVAE's velocity transition (eq:transition_prior); "
                             f"set them to False, 0 and 0 for {self.transition!r}.")
        if self.additional_kl and not self.tactile:
            raise ValueError("additional_kl=True needs tactile=True: p(x_g|z) comes from the tactile branch.")

    @property
    def moves_walks(self) -> bool:
        """Whether training moves half of each mini-batch in the image (``camera_shift`` or ``camera_warp``)."""
        return bool(self.camera_shift or self.camera_warp)

    @property
    def internal_unit(self) -> float:
        """Metres per internal latent unit: where the arithmetic is well-conditioned.

        A KL between Gaussians is unchanged when all its means and standard deviations are scaled
        alike, so the models divide latents, σ_x, σ_g and actions by this unit on the way in and
        multiply latents by it on the way out: same model, same optimum, better numbers for the
        optimiser. Automatic choice: 100 σ_x, at most 1 m, so σ_x is 0.01 internal units and the
        ±25 mm workspace spans ±2.5 for TS-NVAE (1 cm); the σ = 1 m baselines compute in metres.
        Measured in docs/experiments.md#internal-unit.
        """
        return self.unit or min(1.0, 100.0 * self.sigma_x)

    @property
    def axis_units(self) -> tuple[float, ...]:
        """What one internal unit stands for on each latent axis: metres for X and Y, radians for the yaw.

        The yaw's unit is the length unit times σ_θ / σ_x, so σ_θ is as many internal units as σ_x (0.01):
        the transition prior diag(σ_x², σ_x², σ_θ²) has one internal std on every axis, and the wrist's
        ±45 deg span ±2.5 internal units, as the ±25 mm workspace does.
        """
        u = self.internal_unit
        return (u,) * 2 if self.latent_dim == 2 else (u, u, u * self.sigma_theta / self.sigma_x)

    @property
    def internal_sigma_g(self) -> float | tuple[float, ...]:
        """eq:additional_kl's std in internal units: σ_g on X and Y (and σ_θg on the yaw)."""
        if self.latent_dim == 2:
            return self.sigma_g / self.internal_unit
        units = self.axis_units
        return (self.sigma_g / units[0], self.sigma_g / units[1], self.sigma_theta_g / units[2])

    def check_dimensions(self, dimensions: int) -> None:
        """ValueError unless data of ``dimensions`` D (2: x, y; 3: x, y, yaw) fit this latent."""
        if dimensions != self.latent_dim:
            kinds = {2: "(x, y): the paper's protocol", 3: "(x, y, yaw): the full-pose protocol"}
            raise ValueError(f"variant {self.variant} has a {self.latent_dim}-D latent, and these data are "
                             f"{kinds.get(dimensions, f'{dimensions}-D')}; give it data of its own protocol "
                             f"(`collect` for the paper's, `collect --full-pose` for ts-nvae-pose).")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict, source: str = "model settings") -> "ModelConfig":
        return settings.from_dict(cls, values, source)


VARIANTS: dict[str, dict] = {m.name: m.settings for m in methods.METHODS if m.kind == methods.WORLD_MODEL}


def variant(name: str, **overrides) -> ModelConfig:
    """The settings of one of the paper's six models (Table I), with any field overridden."""
    method = methods.get(name, methods.WORLD_MODEL)
    return replace(ModelConfig(variant=name, **method.settings), **overrides)

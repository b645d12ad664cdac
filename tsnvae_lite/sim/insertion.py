"""Insertion, judged by contact physics: does the plug enter the socket to the set depth?

A focused MuJoCo contact model, started from the arm's final pose: the USB-A receptacle (opening
5.12 x 12.5 mm for a 4.5 x 12.0 mm shell, 0.31 and 0.25 mm clearance a side) with a 45 deg lead-in
chamfer, the plug held compliantly (lateral springs for the gel's shear and the fingers' play, a
stiff spring along the descent for the arm's force limit). The hand descends straight down. No
distance is compared with a threshold: a plug whose edge lands on the chamfer slides in, one on the
flat top beyond it stalls. So the catch range is clearance + chamfer, about 1 mm, as the paper found
("the insertion failed when the positioning error was greater than ~1 mm"). With ``yaw=True`` the
plug also turns about its axis on a torsion spring, and the chamfer turns a small yaw error in
(docs/experiments.md#yaw-catch). A separate model, because the cell's arm is kinematic (no
contacts); a 1300-step simulation of two bodies takes a few milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsnvae_lite import files
from tsnvae_lite.gl import mujoco

PLATE_REACH = 0.06  # m: the receptacle's top face reaches this far beyond its chamfer, past the ±25 mm workspace
MAX_OFFSET = PLATE_REACH  # m: up to here the plug lands on the top face in any direction; beyond, it would fall past
MAX_YAW = math.pi / 2  # rad: the shell is symmetric under a half turn, so ±90 deg holds every in-plane pose


@dataclass(frozen=True)
class InsertionConfig:
    """Geometry and compliance of the insertion (metres, newtons, seconds)."""

    plug_size: tuple[float, float] = (0.0045, 0.012)  # m, USB-A shell, X (thin) x Y
    plug_length: float = 0.012  # m, shell length
    opening: tuple[float, float] = (0.00512, 0.0125)  # m, receptacle opening, X x Y
    chamfer: float = 0.00065  # m, 45 deg lead-in at the opening's edge
    socket_depth: float = 0.014  # m, opening to the socket's floor
    required_depth: float = 0.005  # m, the tip must pass this far below the top face to count as inserted
    start_height: float = 0.005  # m, tip above the top face when the descent starts (the cell's hover height)
    overtravel: float = 0.003  # m, the hand's target lies this far beyond the required depth
    speed: float = 0.05  # m/s, descent speed
    lateral_stiffness: float = 2000.0  # N/m, grasp compliance in X and Y (gel shear, finger play)
    axial_stiffness: float = 3000.0  # N/m, along the descent (force limit: 3000 N/m x 11 mm = 33 N)
    friction: float = 0.3  # plastic on metal
    plug_mass: float = 0.02  # kg, plug plus the fingers' moving mass
    timestep: float = 0.0005  # s
    yaw: bool = False  # the plug may turn about its insertion axis (full pose); the paper's 2-D cell holds it square
    yaw_stiffness: float = 0.072  # N m/rad, grasp torsion: the lateral 2000 N/m at the shell's ends, 2000 x (6 mm)²

    @property
    def catch_range(self) -> tuple[float, float]:
        """m per axis: the offset at which the plug's edge just meets the chamfer's outer edge."""
        return tuple((o - p) / 2 + self.chamfer for o, p in zip(self.opening, self.plug_size, strict=True))

    @property
    def yaw_catch_range(self) -> float:
        """rad: the yaw at which the shell's corners, at zero offset, just meet the chamfer's outer edge in X."""
        half_x, half_y = self.plug_size[0] / 2, self.plug_size[1] / 2
        reach = self.opening[0] / 2 + self.chamfer  # corner's X extent half_y sin θ + half_x cos θ must stay within
        radius = math.hypot(half_x, half_y)
        return math.asin(reach / radius) - math.atan2(half_x, half_y)


@dataclass(frozen=True)
class InsertionResult:
    """What one insertion did: success, the positioning error it started from, how deep it got."""

    success: bool
    error_mm: float  # plug axis to socket axis at the start, mm
    error_xy_mm: tuple[float, float]  # the same, per axis, mm
    depth_mm: float  # how far the tip went below the socket's top face, mm (negative: stayed above)
    yaw_error_deg: float = 0.0  # the plug's turn about its axis against the socket's, at the start, deg

    def __str__(self) -> str:
        outcome = "inserted" if self.success else "FAILED"
        yaw = f", yaw {self.yaw_error_deg:+.2f} deg" if self.yaw_error_deg else ""
        return (f"{outcome}: positioning error {self.error_mm:.3f} mm "
                f"(x {self.error_xy_mm[0]:+.3f}, y {self.error_xy_mm[1]:+.3f}{yaw}), "
                f"tip reached {self.depth_mm:.2f} mm deep")


def _box(name: str, centre, half, euler=(0.0, 0.0, 0.0)) -> str:
    c = " ".join(f"{v:.7g}" for v in centre)
    h = " ".join(f"{v:.7g}" for v in half)
    e = " ".join(f"{v:.7g}" for v in euler)
    return f'<geom name="{name}" type="box" pos="{c}" size="{h}" euler="{e}" class="socket"/>'


def _socket_geoms(cfg: InsertionConfig) -> list[str]:
    """The receptacle as boxes: top plates around the chamfered hole, chamfer faces, walls, floor."""
    ox, oy = cfg.opening[0] / 2, cfg.opening[1] / 2
    c, far, plate = cfg.chamfer, PLATE_REACH, 0.002
    geoms = [
        _box("top_px", (ox + c + far / 2, 0, -plate / 2), (far / 2, oy + c + far, plate / 2)),
        _box("top_nx", (-(ox + c + far / 2), 0, -plate / 2), (far / 2, oy + c + far, plate / 2)),
        _box("top_py", (0, oy + c + far / 2, -plate / 2), (ox + c, far / 2, plate / 2)),
        _box("top_ny", (0, -(oy + c + far / 2), -plate / 2), (ox + c, far / 2, plate / 2)),
    ]
    wall_h = (cfg.socket_depth - c) / 2
    wall_z = -c - wall_h
    geoms += [
        _box("wall_px", (ox + far / 2, 0, wall_z), (far / 2, oy + far, wall_h)),
        _box("wall_nx", (-(ox + far / 2), 0, wall_z), (far / 2, oy + far, wall_h)),
        _box("wall_py", (0, oy + far / 2, wall_z), (ox, far / 2, wall_h)),
        _box("wall_ny", (0, -(oy + far / 2), wall_z), (ox, far / 2, wall_h)),
        _box("floor", (0, 0, -cfg.socket_depth - 0.001), (ox + far, oy + far, 0.001)),
    ]
    # Chamfers: boxes whose upper face is the 45 deg slope from the opening's edge (depth c) to the
    # plates' inner edge (depth 0). Half-length along the slope is exactly half the slope, so the box
    # stays inside the wall material and never stands proud of the top face.
    half_slope, thick = c / math.sqrt(2), 0.002
    for sign in (1, -1):
        mid = np.array([sign * (ox + c / 2), 0.0, -c / 2])
        normal = np.array([-sign, 0.0, 1.0]) / math.sqrt(2)
        centre = mid - thick * normal
        geoms.append(_box(f"chamfer_{'p' if sign > 0 else 'n'}x", centre, (half_slope, oy + c, thick),
                          (0.0, -sign * math.pi / 4, 0.0)))
        mid = np.array([0.0, sign * (oy + c / 2), -c / 2])
        normal = np.array([0.0, -sign, 1.0]) / math.sqrt(2)
        centre = mid - thick * normal
        geoms.append(_box(f"chamfer_{'p' if sign > 0 else 'n'}y", centre, (ox + c, half_slope, thick),
                          (sign * math.pi / 4, 0.0, 0.0)))
    return geoms


def model_xml(cfg: InsertionConfig = InsertionConfig()) -> str:
    """MJCF of the focused insertion model: the socket's top face at z = 0, the plug tip at its body origin."""
    px, py = cfg.plug_size[0] / 2, cfg.plug_size[1] / 2
    damping_lat = 2 * math.sqrt(cfg.lateral_stiffness * cfg.plug_mass)  # critically damped
    damping_ax = 2 * math.sqrt(cfg.axial_stiffness * cfg.plug_mass)
    yaw_joint = ""
    if cfg.yaw:
        inertia = cfg.plug_mass * (cfg.plug_size[0] ** 2 + cfg.plug_size[1] ** 2) / 12  # the shell as a box, about z
        damping_yaw = 2 * math.sqrt(cfg.yaw_stiffness * inertia)
        yaw_joint = (f'\n      <joint name="yaw" type="hinge" axis="0 0 1" stiffness="{cfg.yaw_stiffness:.7g}" '
                     f'damping="{damping_yaw:.7g}"/>')
    return f"""
<mujoco model="usb_insertion">
  <compiler angle="radian"/>
  <option timestep="{cfg.timestep}" gravity="0 0 -9.81" cone="elliptic" impratio="5"/>
  <default>
    <geom solref="0.002 1" solimp="0.95 0.99 0.0002" friction="{cfg.friction} 0.005 0.0001" condim="3"/>
    <default class="socket"><geom rgba="0.1 0.1 0.1 1"/></default>
  </default>
  <worldbody>
    {chr(10).join(_socket_geoms(cfg))}
    <body name="plug">
      <joint name="x" type="slide" axis="1 0 0" stiffness="{cfg.lateral_stiffness}" damping="{damping_lat}"/>
      <joint name="y" type="slide" axis="0 1 0" stiffness="{cfg.lateral_stiffness}" damping="{damping_lat}"/>{yaw_joint}
      <joint name="z" type="slide" axis="0 0 1" damping="{damping_ax}"/>
      <geom name="shell" type="box" pos="0 0 {cfg.plug_length / 2}" size="{px} {py} {cfg.plug_length / 2}"
            mass="{cfg.plug_mass}" rgba="0.72 0.73 0.75 1"/>
    </body>
  </worldbody>
  <actuator>
    <position name="descend" joint="z" kp="{cfg.axial_stiffness}"/>
  </actuator>
</mujoco>
"""


class InsertionSim:
    """Runs insertions; build once, then :meth:`trial` as often as needed (a few ms each)."""

    def __init__(self, config: InsertionConfig = InsertionConfig()):
        self.config = config
        self.model = mujoco.MjModel.from_xml_string(model_xml(config))
        self.data = mujoco.MjData(self.model)

    def trial(self, error_xy: np.ndarray, yaw_error: float = 0.0) -> InsertionResult:
        """Insert a plug whose axis starts ``error_xy`` (m, (2,)) from the socket's axis, turned ``yaw_error`` (rad)."""
        cfg, m, d = self.config, self.model, self.data
        error_xy = np.asarray(error_xy, dtype=float).reshape(2)
        yaw_error = check_yaw(yaw_error)
        if yaw_error and not cfg.yaw:
            raise ValueError(f"yaw_error={yaw_error!r} rad: this insertion model holds the plug square; build it "
                             f"with InsertionConfig(yaw=True) to turn it.")
        mujoco.mj_resetData(m, d)
        # The hand stays put (the arm holds its final pose); only the springs' rest points move the plug.
        held = (*error_xy, yaw_error) if cfg.yaw else tuple(error_xy)
        d.qpos[:] = (*held, cfg.start_height)
        m.qpos_spring[:len(held)] = held
        target = -(cfg.required_depth + cfg.overtravel)
        travel_time = (cfg.start_height - target) / cfg.speed
        settle = 0.05  # s at the bottom, so a plug still sliding down the chamfer can finish
        steps_per_chunk = 10
        chunk = steps_per_chunk * cfg.timestep
        t = 0.0
        while t < travel_time + settle:
            d.ctrl[0] = max(target, cfg.start_height - cfg.speed * t)
            mujoco.mj_step(m, d, nstep=steps_per_chunk)
            t += chunk
        depth = -float(d.qpos[-1])
        return InsertionResult(
            success=depth >= cfg.required_depth,
            error_mm=float(np.hypot(*error_xy) * 1000),
            error_xy_mm=(float(error_xy[0] * 1000), float(error_xy[1] * 1000)),
            depth_mm=depth * 1000,
            yaw_error_deg=math.degrees(yaw_error),
        )


def check_yaw(yaw: float) -> float:
    """``yaw`` (rad) as a float, or ValueError naming it and the limit, ±90 deg."""
    yaw = float(yaw)
    if not abs(yaw) <= MAX_YAW:  # also NaN
        raise ValueError(f"yaw {math.degrees(yaw):g} deg: give a turn within ±{math.degrees(MAX_YAW):g} deg; the "
                         f"USB-A shell is symmetric under a half turn, so that range holds every in-plane pose.")
    return yaw


def _check_offsets(offsets_mm: list[float], trials: int) -> None:
    bad = [v for v in offsets_mm if not 0 <= v <= MAX_OFFSET * 1000]  # also NaN
    if bad:
        raise ValueError(f"offsets {', '.join(f'{v:g}' for v in bad)} mm: give offsets from 0 to "
                         f"{MAX_OFFSET * 1000:g} mm; beyond, the plug would fall past the socket model's top face.")
    if trials < 1:
        raise ValueError(f"trials={trials!r}: run at least one trial an offset.")


def success_curve(offsets_mm: list[float], trials: int, seed: int = 0,
                  sim: InsertionSim | None = None) -> list[dict]:
    """Success rate against positioning error, each trial in a random direction (seeded).

    Returns ``[{"offset_mm", "success_rate", "trials"}, ...]``. This drives the focused model
    directly; :func:`tsnvae_lite.sim.cell.Cell.insert` is the same model started from the arm.
    """
    _check_offsets(offsets_mm, trials)
    sim = sim or InsertionSim()
    rng = np.random.default_rng(seed)
    rows = []
    for offset in offsets_mm:
        angles = rng.uniform(0, 2 * np.pi, size=trials)
        wins = sum(sim.trial(offset / 1000 * np.array([math.cos(a), math.sin(a)])).success for a in angles)
        rows.append({"offset_mm": float(offset), "success_rate": wins / trials, "trials": trials})
    return rows


def yaw_curve(yaw_offsets_deg: list[float], offsets_mm: list[float], trials: int, seed: int = 0,
              sim: InsertionSim | None = None) -> list[dict]:
    """Success rate against yaw error, at each positioning error: the plug turned by ± the yaw (a
    random sign) and offset in a random direction, both seeded.

    Returns ``[{"offset_mm", "yaw_deg", "success_rate", "trials"}, ...]``, offsets outer, yaws inner.
    """
    _check_offsets(offsets_mm, trials)
    for yaw in yaw_offsets_deg:
        if not yaw >= 0:
            raise ValueError(f"yaw offset {yaw:g} deg: give yaw errors from 0 to {math.degrees(MAX_YAW):g} deg; "
                             f"each trial turns the plug one way or the other at random.")
        check_yaw(math.radians(yaw))
    sim = sim or InsertionSim(InsertionConfig(yaw=True))
    rng = np.random.default_rng(seed)
    rows = []
    for offset in offsets_mm:
        for yaw in yaw_offsets_deg:
            angles, signs = rng.uniform(0, 2 * np.pi, size=trials), rng.choice([-1.0, 1.0], size=trials)
            wins = sum(sim.trial(offset / 1000 * np.array([math.cos(a), math.sin(a)]), math.radians(sign * yaw)).success
                       for a, sign in zip(angles, signs, strict=True))
            rows.append({"offset_mm": float(offset), "yaw_deg": float(yaw), "success_rate": wins / trials,
                         "trials": trials})
    return rows


def yaw_catch_deg(rows: list[dict], offset_mm: float = 0.0) -> float | None:
    """The largest yaw (deg) of ``yaw_curve`` rows up to which every trial at ``offset_mm`` inserted, or None."""
    caught = None
    for row in sorted((r for r in rows if r["offset_mm"] == offset_mm), key=lambda r: r["yaw_deg"]):
        if row["success_rate"] < 1.0:
            break
        caught = row["yaw_deg"]
    return caught


def plot_yaw_curve(rows: list[dict], path=None, ax=None):
    """Success rate against yaw error, one line per positioning error; save to ``path`` if given."""
    ax, own = _success_axes(ax, path)
    for offset in sorted({r["offset_mm"] for r in rows}):
        line = [r for r in rows if r["offset_mm"] == offset]
        ax.plot([r["yaw_deg"] for r in line], [100 * r["success_rate"] for r in line], "o-", label=f"{offset:g} mm")
    ax.axvline(math.degrees(InsertionConfig().yaw_catch_range), color="grey", ls="--", lw=1,
               label="corners meet the chamfer's edge")
    ax.set_xlabel("yaw error [deg]")
    ax.legend(loc="best", fontsize="small", title="positioning error")
    ax.set_title(f"Insertion in yaw by contact physics ({rows[0]['trials']} trials a point)" if rows else "Insertion")
    return _save(ax, path, own)


def plot_curve(rows: list[dict], path=None, ax=None):
    """Draw success rate against offset; save to ``path`` if given. Returns the axes."""
    ax, own = _success_axes(ax, path)
    offsets = [r["offset_mm"] for r in rows]
    ax.plot(offsets, [100 * r["success_rate"] for r in rows], "o-")
    ax.axvline(1.0, color="grey", ls="--", lw=1, label="~1 mm (the paper's finding)")
    ax.set_xlabel("positioning error [mm]")
    ax.legend(loc="upper right")
    ax.set_title(f"Insertion by contact physics ({rows[0]['trials']} trials a point)" if rows else "Insertion")
    return _save(ax, path, own)


def _success_axes(ax, path):
    """The axes to draw a success rate on (new ones if ``ax`` is None), and whether they are this call's own."""
    import matplotlib

    if ax is None and path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(5, 3.2))
    ax.set_ylabel("insertion success [%]")
    ax.set_ylim(-5, 105)
    return ax, own


def _save(ax, path, own: bool):
    if path is not None:
        import matplotlib.pyplot as plt

        ax.figure.tight_layout()
        files.savefig(ax.figure, path, dpi=120)
        if own:
            plt.close(ax.figure)
    return ax

"""Mirror a MuJoCo model into meshcat: every visual geom as a meshcat primitive, posed from MjData.

Each geom becomes the meshcat object ``/meshcat/cell/<geom name or gN>`` with its MuJoCo colour,
placed by its world pose (``geom_xpos``, ``geom_xmat``), so one ``update(data)`` call moves the whole
cell. MuJoCo cylinders and capsules run along their local z axis, meshcat's along y, hence the fixed
rotation in :data:`_Y_TO_Z`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from tsnvae_lite.gl import mujoco
from tsnvae_lite.viz import window as _window  # noqa: F401  silences pyzmq's warning before meshcat loads

# isort: split
import meshcat  # noqa: E402  (after the filter above)
import meshcat.animation  # noqa: E402
import meshcat.geometry as mg  # noqa: E402

_Y_TO_Z = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)  # meshcat y -> MuJoCo z
VISUAL_GROUPS = (0, 1, 2)  # MuJoCo's default visible geom groups; the scene puts collision-only geoms in 3+


def _hex(rgba: np.ndarray) -> int:
    r, g, b = (np.clip(rgba[:3], 0, 1) * 255).round().astype(int)
    return int(r) << 16 | int(g) << 8 | int(b)


def material(rgba: np.ndarray, opacity: float | None = None, texture: mg.ImageTexture | None = None
              ) -> mg.MeshLambertMaterial:
    alpha = float(rgba[3]) if opacity is None else opacity
    return mg.MeshLambertMaterial(color=_hex(rgba), opacity=alpha, transparent=alpha < 1, map=texture)


def _texture(model: mujoco.MjModel, material: int, max_side: int = 256) -> mg.ImageTexture | None:
    """A material's colour texture as a PNG, shrunk so the static page stays small."""
    from PIL import Image

    tex = model.mat_texid[material, mujoco.mjtTextureRole.mjTEXROLE_RGB] if material >= 0 else -1
    if tex < 0:
        return None
    h, w, c = model.tex_height[tex], model.tex_width[tex], model.tex_nchannel[tex]
    pixels = model.tex_data[model.tex_adr[tex]:model.tex_adr[tex] + h * w * c].reshape(h, w, c)
    image = Image.fromarray(np.ascontiguousarray(pixels[..., :3]))
    image.thumbnail((max_side, max_side))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return mg.ImageTexture(image=mg.PngImage(buffer.getvalue()))


def geom_shape(model: mujoco.MjModel, geom: int) -> tuple[mg.Geometry, np.ndarray]:
    """The meshcat geometry of one MuJoCo geom, and the fixed transform from it to the geom frame."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    t = mujoco.mjtGeom
    if kind == t.mjGEOM_BOX:
        return mg.Box(2 * size), np.eye(4)
    if kind == t.mjGEOM_SPHERE:
        return mg.Sphere(size[0]), np.eye(4)
    if kind == t.mjGEOM_ELLIPSOID:
        return mg.Ellipsoid(size), np.eye(4)
    if kind == t.mjGEOM_CYLINDER:
        return mg.Cylinder(2 * size[1], size[0]), _Y_TO_Z
    if kind == t.mjGEOM_CAPSULE:  # meshcat has no capsule: the cylinder with its caps as one mesh
        return _capsule_mesh(size[0], size[1]), np.eye(4)
    if kind == t.mjGEOM_PLANE:
        extent = [2 * s if s > 0 else 2.0 for s in size[:2]]  # an infinite plane is drawn 2 m wide
        return mg.Box([extent[0], extent[1], 1e-4]), np.eye(4)
    if kind == t.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return mg.TriangularMeshGeometry(model.mesh_vert[v0:v0 + nv], model.mesh_face[f0:f0 + nf]), np.eye(4)
    raise ValueError(f"geom {geom} has type {kind}, which the meshcat mirror cannot draw (heightfields, SDFs).")


def _capsule_mesh(radius: float, half_length: float, segments: int = 16) -> mg.TriangularMeshGeometry:
    """A capsule along z: two hemispheres, each with its own equator ring, joined by the cylinder."""
    quarter = np.linspace(0, np.pi / 2, segments // 4 + 1)
    theta = np.concatenate([quarter, quarter + np.pi / 2])  # polar angle of each ring, top pole first
    shift = np.where(np.arange(theta.size) < quarter.size, half_length, -half_length)
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    xyz = radius * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    xyz[..., 2] += shift[:, None]
    faces = []
    for ring in range(theta.size - 1):
        for j in range(segments):
            a, b = ring * segments + j, ring * segments + (j + 1) % segments
            faces += [[a, a + segments, b], [b, a + segments, b + segments]]
    return mg.TriangularMeshGeometry(xyz.reshape(-1, 3), np.array(faces))


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation.reshape(3, 3), position
    return pose


@dataclass(frozen=True)
class GeomView:
    geom: int
    path: str
    offset: np.ndarray  # meshcat object frame -> geom frame


class Mirror:
    """The visual geoms of ``model`` drawn in ``vis``, kept in step by :meth:`update`."""

    def __init__(self, vis: meshcat.Visualizer, model: mujoco.MjModel, root: str = "cell",
                 groups: tuple[int, ...] = VISUAL_GROUPS) -> None:
        self.vis, self.model, self.root = vis, model, root
        self.views: list[GeomView] = []
        for geom in range(model.ngeom):
            rgba = self.rgba(geom)
            if model.geom_group[geom] not in groups or rgba[3] == 0:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"g{geom}"
            shape, offset = geom_shape(model, geom)
            path = f"{root}/{name}"
            texture = _texture(model, model.geom_matid[geom])
            vis[path].set_object(shape, material(np.ones(4) if texture else rgba, texture=texture))
            self.views.append(GeomView(geom, path, offset))

    def rgba(self, geom: int) -> np.ndarray:
        material = self.model.geom_matid[geom]
        return self.model.mat_rgba[material] if material >= 0 else self.model.geom_rgba[geom]

    def poses(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        return {v.path: _pose(data.geom_xpos[v.geom], data.geom_xmat[v.geom]) @ v.offset for v in self.views}

    def update(self, data: mujoco.MjData) -> None:
        for path, pose in self.poses(data).items():
            self.vis[path].set_transform(pose)

    def geoms_of_body(self, body: int) -> list[GeomView]:
        """The mirrored geoms of ``body`` and of every body below it."""
        below = {b for b in range(self.model.nbody) if _is_below(self.model, b, body)}
        return [v for v in self.views if self.model.geom_bodyid[v.geom] in below]


def _is_below(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body != ancestor and body != 0:
        body = model.body_parentid[body]
    return body == ancestor


def look_at(vis: meshcat.Visualizer, target: np.ndarray, eye: np.ndarray, fov_deg: float = 40.0,
            root: str = "cell") -> None:
    """Point meshcat's camera from ``eye`` at ``target`` (world coordinates, z up, metres).

    meshcat 0.3.2's orbit controls always look at the viewer's origin, so the mirrored scene
    (everything under ``root``) is shifted to put ``target`` there, and the camera sits at
    ``eye - target``. The camera's parent frame turns three.js's y-up into the world's z-up, so
    (dx, dy, dz) is written (dx, dz, -dy).
    """
    shift = np.eye(4)
    shift[:3, 3] = -np.asarray(target, float)
    vis[root].set_transform(shift)
    dx, dy, dz = np.asarray(eye, float) - np.asarray(target, float)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [float(dx), float(dz), float(-dy)])
    camera.set_property("fov", float(fov_deg))


def frustum(vis: meshcat.Visualizer, path: str, pose: np.ndarray, fovy_deg: float, aspect: float = 1.0,
            depth: float = 0.08, color: int = 0xffcc00) -> None:
    """Draw a camera's viewing pyramid: ``pose`` is the camera frame (MuJoCo: looks along -z, y up)."""
    half_h = depth * np.tan(np.radians(fovy_deg) / 2)
    half_w = half_h * aspect
    corners = [np.array([sx * half_w, sy * half_h, -depth]) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    segments = []
    for i, corner in enumerate(corners):
        segments += [np.zeros(3), corner, corner, corners[(i + 1) % 4]]
    vis[path].set_object(mg.LineSegments(mg.PointsGeometry(np.array(segments).T), mg.LineBasicMaterial(color=color)))
    vis[path].set_transform(pose)


def project(points: np.ndarray, target: np.ndarray, eye: np.ndarray, fov_deg: float,
            width: int, height: int) -> np.ndarray:
    """Pixel coordinates (u right, v down) of world ``points`` (N, 3) in the view :func:`look_at` sets up.

    The same pinhole as three.js's perspective camera: vertical field of view, z up.
    """
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.atleast_2d(points) - eye
    depth = rel @ forward
    focal = 1 / np.tan(np.radians(fov_deg) / 2)
    x_ndc = focal * (rel @ right) / depth / (width / height)
    y_ndc = focal * (rel @ up) / depth
    return np.stack([(x_ndc + 1) / 2 * width, (1 - y_ndc) / 2 * height], axis=-1)

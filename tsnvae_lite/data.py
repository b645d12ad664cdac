"""The paper's data protocol ("Data collection") and its data files.

An episode: grasp the plug with a random pose, pull it out upward (the arm starts at the
insertion position for that grasp, the plug just above the socket), observe the camera image I_0
and the tactile image I_z there, then random-walk above the hub with actions uniform in
±0.01 m/s in X and Y at 2 Hz for 20 steps. The paper collected 30 such episodes (600 transitions).
TS-NVAE trains on the camera, tactile and action arrays only; the ``eval_`` arrays are the
simulator's ground truth, for scoring a latent space or a controller afterwards (:class:`Dataset`
lists the keys). Files load with ``np.load(allow_pickle=False)`` once their headers pass the protocol, and
are written atomically. The full-pose protocol (``CellConfig.full_pose()``) adds a yaw to the grasp, the
actions and the positions.
"""

from __future__ import annotations

import json
import os
import time
import zipfile
import zlib
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from tsnvae_lite import archives, files, settings
from tsnvae_lite.sim.config import CellConfig

FORMAT = "tsnvae-lite/dataset"
FORMAT_VERSION = 1
TRAINING_KEYS = ("camera", "tactile", "action")
EVAL_KEYS = ("eval_position", "eval_insertion_position", "eval_grasp")
DTYPES = {"camera": np.uint8, "action": np.float32, "eval_position": np.float64,
          "eval_insertion_position": np.float64, "eval_grasp": np.float64}
MAX_REDRAWS = 1000
MEMORY_SHARE = 0.5  # of the machine's memory, at most, for one collection's arrays
META_BYTES = 2 ** 20  # the metadata's JSON at most: it holds settings and versions, some kilobytes


class DatasetError(ValueError):
    """A data file that cannot be used; the message names the file, the problem and the fix."""


def random_action(rng: np.random.Generator, action_range: float, yaw_range: float = 0.0) -> np.ndarray:
    """One random-walk action, uniform in ±``action_range`` m/s in X and Y (float64, (2,)), and with a
    ``yaw_range`` uniform in ±that rad/s about the vertical ((3,))."""
    xy = rng.uniform(-action_range, action_range, size=2)
    return np.append(xy, rng.uniform(-yaw_range, yaw_range)) if yaw_range else xy


@dataclass
class Dataset:
    """A loaded (or freshly collected) data file. Its keys:

    camera                   (N, H+1, R, R, 3) uint8   I_0 ... I_H, the wrist camera
    tactile                  (N, T, T, 3) uint8         I_z, one per episode: the GelSight finger's image
    action                   (N, H, D) float32          u_t, m/s in X and Y (and rad/s in yaw)
    eval_position            (N, H+1, D) float64        true TCP XY, m (and yaw, rad)
    eval_insertion_position  (N, D) float64             x_g, TCP XY that puts the plug over the socket, m (and yaw, rad)
    eval_grasp               (N, 3) float64             (offset_x m, offset_y m, tilt rad) (and yaw rad: (N, 4))
    meta                     0-d str                    JSON: format, config, seed, scene (scene.fingerprint), versions

    D is 2 in the paper's protocol and 3 in the full-pose one (:attr:`dimensions`).
    """

    camera: np.ndarray
    tactile: np.ndarray
    action: np.ndarray
    eval_position: np.ndarray
    eval_insertion_position: np.ndarray
    eval_grasp: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def episodes(self) -> int:
        return int(self.action.shape[0])

    @property
    def steps(self) -> int:
        return int(self.action.shape[1])

    @property
    def dimensions(self) -> int:
        """D: 2 for (x, y), 3 for the full pose (x, y, yaw)."""
        return int(self.action.shape[2])

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in TRAINING_KEYS + EVAL_KEYS}

    def cell_config(self) -> CellConfig:
        """The cell the file was collected in, as its meta records it (the kit's cell if it records none)."""
        recorded = self.meta.get("config")
        return settings.from_dict(CellConfig, recorded, "the data file's cell settings") if isinstance(recorded, dict) \
            else CellConfig()

    def head(self, episodes: int) -> "Dataset":
        """The first ``episodes`` episodes (views, not copies), e.g. for a sample-efficiency sweep."""
        if not 1 <= episodes <= self.episodes:
            raise ValueError(f"episodes={episodes!r}: this dataset holds {self.episodes}; "
                             f"ask for 1 to {self.episodes}.")
        return Dataset(**{k: v[:episodes] for k, v in self.arrays().items()},
                       meta={**self.meta, "head_of_episodes": self.episodes})


def _versions() -> dict[str, str]:
    out = {}
    for name in ("tsnvae-lite", "numpy", "mujoco", "mink"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def collect(config: CellConfig = CellConfig(), progress: bool = True, cell=None) -> Dataset:
    """Run the data protocol for ``config.episodes`` episodes of ``config.steps`` steps.

    Every draw comes from one generator seeded with ``config.seed``: first the episodes' grasps (a
    Latin hypercube over ±3 mm, :meth:`GraspPose.stratified`), then the actions, episode by episode,
    so the same seed gives the same arrays; the tactile noise is the sensor's, reseeded with
    ``config.seed`` at the first episode, so a ``cell`` used before collects the same. An action
    whose end point would leave the workspace box is drawn again (the real arm's safety plane would
    refuse it).
    """
    from tqdm.auto import tqdm

    from tsnvae_lite.sim import Cell, GraspPose, scene

    check_fits_memory(config)
    started = time.perf_counter()
    cell = cell or Cell(config)
    if cell.config != config:
        raise ValueError("the cell passed to collect() was built with another config; pass a matching one or none.")
    rng = np.random.default_rng(config.seed)
    n, h, r = config.episodes, config.steps, config.camera_resolution
    pose = config.is_full_pose
    d = 3 if pose else 2
    camera = np.zeros((n, h + 1, r, r, 3), np.uint8)
    action = np.zeros((n, h, d), np.float32)
    position = np.zeros((n, h + 1, d))
    insertion = np.zeros((n, d))
    grasp = np.zeros((n, d + 1))
    tactile = []
    redraws = 0
    bar = tqdm(total=n * h, desc="collect", unit="step", disable=not progress)
    for e, held in enumerate(GraspPose.stratified(rng, config.grasp_offset, n, config.grasp_yaw)):
        # at the insertion position: the plug just pulled out of the socket
        cell.reset(held, noise_seed=config.seed if e == 0 else None)
        grasp[e], insertion[e] = held.as_array(with_yaw=pose), cell.insertion_position()
        tactile.append(cell.tactile_image())
        camera[e, 0], position[e, 0] = cell.camera_image(), cell.tcp_pose()
        for t in range(h):
            for _ in range(MAX_REDRAWS):
                u = random_action(rng, config.action_range, config.yaw_action_range).astype(np.float32)
                if cell.would_stay_inside(u, config.collect_period):
                    break
                redraws += 1
            action[e, t] = u
            position[e, t + 1] = cell.step(u, config.collect_period)
            camera[e, t + 1] = cell.camera_image()
            bar.update(1)
    bar.close()
    units = ({"action": "m/s, m/s, rad/s", "eval_position": "m, m, rad", "eval_insertion_position": "m, m, rad",
              "eval_grasp": "m, m, rad, rad"} if pose else
             {"action": "m/s", "eval_position": "m", "eval_insertion_position": "m", "eval_grasp": "m, m, rad"})
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "config": config.to_dict(), "seed": config.seed,
            "scene": scene.fingerprint(),
            "versions": _versions(), "redrawn_actions": redraws,
            "units": {**units, "tactile": "uint8 RGB (GelSight model)"},
            "sensor": asdict(cell.sensor.config), "collect_seconds": round(time.perf_counter() - started, 3)}
    return Dataset(camera, np.stack(tactile), action, position, insertion, grasp, meta)


def check_fits_memory(config: CellConfig) -> None:
    """Raise ValueError, before any work, when ``config``'s camera images would not fit in memory."""
    needed = config.episodes * (config.steps + 1) * config.camera_resolution ** 2 * 3
    try:
        memory = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not POSIX: no limit known
        return
    if needed > MEMORY_SHARE * memory:
        most = int(MEMORY_SHARE * memory // ((config.steps + 1) * config.camera_resolution ** 2 * 3))
        raise ValueError(f"episodes={config.episodes}: {needed / 1e9:.1f} GB of camera images, more than half of "
                         f"this machine's {memory / 1e9:.1f} GB; collect at most {most} episodes of {config.steps} "
                         "steps.")


def save(dataset: Dataset, path: str | os.PathLike) -> Path:
    """Write ``dataset`` to ``path`` (.npz) atomically: a temporary file in the same folder, then os.replace."""
    meta = np.array(json.dumps(dataset.meta, sort_keys=True))  # a 0-d str array: loads without pickle
    with files.atomic_open(path) as handle:
        np.savez_compressed(handle, meta=meta, **dataset.arrays())
    return Path(path)


def _fail(path: Path, problem: str, fix: str | None = None) -> DatasetError:
    fix = fix or (f"write it again with `python -m tsnvae_lite collect --out {path} --force` "
                  f"(format {FORMAT} version {FORMAT_VERSION})")
    return DatasetError(f"{path}: {problem}. Fix: {fix}.")


def load(path: str | os.PathLike) -> Dataset:
    """Read and check a data file: format and version, keys, shapes and dtypes. Raises :class:`DatasetError`.

    The arrays' headers are judged against the protocol and the memory available before any array is
    inflated (:mod:`tsnvae_lite.archives`), so a crafted file costs no more than its headers."""
    path = Path(path)
    try:
        if not path.is_file():
            raise DatasetError(f"{path}: no such file. Fix: make it with `python -m tsnvae_lite collect --out {path}`.")
        members = archives.npy_members(path)
        with np.load(path, allow_pickle=False) as npz:
            meta = _meta(path, members, npz)
            missing = [k for k in TRAINING_KEYS + EVAL_KEYS if k not in members]
            if missing:
                raise _fail(path, f"missing {', '.join(missing)}")
            _check_arrays(path, members)
            archives.check_memory(sum(members[k].nbytes for k in TRAINING_KEYS + EVAL_KEYS), "its arrays")
            arrays = {k: npz[k] for k in TRAINING_KEYS + EVAL_KEYS}
    except DatasetError:
        raise
    except archives.ArchiveError as err:
        raise _fail(path, str(err), err.fix) from None
    except MemoryError:
        raise _fail(path, "its arrays do not fit in the memory available now", archives.MEMORY_FIX) from None
    except (zipfile.BadZipFile, zlib.error, EOFError, KeyError, NotImplementedError, ValueError) as err:
        raise _fail(path, f"not a readable .npz file, truncated or corrupt ({type(err).__name__}: {err})") from None
    except OSError as err:
        raise DatasetError(files.describe(err, path, "not read", "check that disk and the file's permissions")
                           + ".") from None
    _check_values(path, arrays, meta)
    return Dataset(**arrays, meta=meta)


def _meta(path: Path, members: dict[str, archives.Member], npz) -> dict:
    """The data file's metadata, checked to be this kit's format and version before its arrays are judged."""
    if "meta" not in members:
        raise _fail(path, f"not a tsnvae-lite data file (no 'meta' entry; it holds {sorted(members)})")
    declared = members["meta"]
    if declared.shape != () or declared.dtype.kind != "U" or declared.nbytes > META_BYTES:
        raise _fail(path, f"'meta.npy' declares shape {declared.shape} of {declared.dtype}, and the metadata is "
                          f"a 0-d str of at most {archives.size(META_BYTES)}")
    text = str(npz["meta"][()])
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as err:
        raise _fail(path, f"its metadata is not JSON ({err})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _fail(path, "not a tsnvae-lite data file "
                          f"(format {meta.get('format') if isinstance(meta, dict) else meta!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise _fail(path, f"format version {meta.get('format_version')!r}, this kit reads version {FORMAT_VERSION}")
    return meta


def same_protocol(dataset: Dataset, config: CellConfig) -> bool:
    """Whether ``dataset`` was collected with ``config`` in this kit's scene (its cameras' fingerprint);
    if not, collect it again rather than reuse it."""
    from tsnvae_lite.sim import scene

    recorded = dataset.meta.get("config")
    if not isinstance(recorded, dict):
        return False
    kit = config.to_dict()  # a setting the file predates had its default then
    return {**CellConfig().to_dict(), **recorded} == kit and set(recorded) <= set(kit) \
        and dataset.meta.get("scene") == scene.fingerprint()


def _check_values(path: Path, a: dict[str, np.ndarray], meta: dict) -> None:
    """Finite everywhere; actions within the protocol's range; positions inside the workspace; grasps on the gel."""
    for key, values in a.items():
        if values.dtype.kind == "f" and not np.isfinite(values).all():
            bad = np.argwhere(~np.isfinite(values))[0]
            raise _fail(path, f"'{key}' holds {values[tuple(bad)]} at index {tuple(int(i) for i in bad)}: "
                              f"every value must be a finite number")
    recorded = meta.get("config") if isinstance(meta.get("config"), dict) else {}

    def setting(name: str) -> float:  # the protocol the file records, else the kit's
        value = recorded.get(name, getattr(CellConfig, name))
        if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
            raise _fail(path, f"its recorded {name} is {value!r}, not a length or speed")
        return float(value)

    turned = 1.0 if a["action"].shape[2] == 2 else np.sqrt(2.0)  # a yawed tool turns the grasp's offsets
    limits = {"action": (setting("action_range"), "m/s", "the protocol's action range"),
              "eval_position": (setting("workspace_half_width") + turned * setting("grasp_offset"), "m",
                                "the workspace, from the insertion position"),
              "eval_grasp": (setting("grasp_offset"), "m", "the grasp offsets")}
    relative = {"action": a["action"][..., :2],
                "eval_position": (a["eval_position"] - a["eval_insertion_position"][:, None])[..., :2],
                "eval_grasp": a["eval_grasp"][:, :2]}
    if a["action"].shape[2] == 3:
        limits |= {"yaw_rate": (setting("yaw_action_range"), "rad/s", "the protocol's yaw-rate range"),
                   "yaw": (setting("yaw_limit"), "rad", "the wrist's yaw range"),
                   "grasp_yaw": (setting("grasp_yaw"), "rad", "the grasp's yaw range")}
        relative |= {"yaw_rate": a["action"][..., 2], "yaw": a["eval_position"][..., 2],
                     "grasp_yaw": a["eval_grasp"][:, 3]}
    for key, (limit, unit, what) in limits.items():
        largest = float(np.abs(relative[key]).max(initial=0.0))
        if largest > limit * (1 + 1e-6) + 1e-9:
            raise _fail(path, f"'{key}' reaches {largest:.4g} {unit}, beyond ±{limit:.4g} {unit} ({what})")


def _check_arrays(path: Path, a: dict[str, archives.Member]) -> None:
    """The arrays' dtypes and shapes, as their headers declare them, against the protocol."""
    for key, dtype in DTYPES.items():
        if a[key].dtype != dtype:
            raise _fail(path, f"'{key}' has dtype {a[key].dtype}, expected {np.dtype(dtype)}")
    if a["action"].ndim != 3 or a["action"].shape[2] not in (2, 3):
        raise _fail(path, f"'action' has shape {a['action'].shape}, expected (episodes, steps, 2), or 3 in full pose")
    n, h, d = a["action"].shape
    cam = a["camera"]
    if cam.ndim != 5 or cam.shape[:2] != (n, h + 1) or cam.shape[4] != 3 or cam.shape[2] != cam.shape[3]:
        raise _fail(path, f"'camera' has shape {cam.shape}, expected ({n}, {h + 1}, R, R, 3)")
    tac = a["tactile"]
    raw_depth = tac.ndim == 3 and tac.dtype == np.float32
    rgb = tac.ndim == 4 and tac.shape[3] == 3 and tac.dtype == np.uint8
    if tac.shape[:1] != (n,) or not (raw_depth or rgb):
        raise _fail(path, f"'tactile' has shape {tac.shape} and dtype {tac.dtype}, expected ({n}, T, T) float32 "
                          f"depth or ({n}, T, T, 3) uint8 images")
    expected = {"eval_position": (n, h + 1, d), "eval_insertion_position": (n, d), "eval_grasp": (n, d + 1)}
    for key, shape in expected.items():
        if a[key].shape != shape:
            raise _fail(path, f"'{key}' has shape {a[key].shape}, expected {shape}")

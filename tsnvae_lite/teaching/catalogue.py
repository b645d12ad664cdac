"""Every exercise and open question of the kit: its lesson, its points, and for an exercise where its
reference lives and the seeded inputs its check draws.

:data:`EXERCISES` lists them in the order the lessons teach them; :mod:`tsnvae_lite.teaching.exercises`
checks a student's function against them, and the notebooks' grading metadata takes its points from
here (:data:`QUESTIONS` for the answers a lecturer reads).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

InputMaker = Callable[[np.random.Generator], dict[str, Any]]


VISIBLE_SEED, HIDDEN_SEED = 0, 20260  # the student's check draws its cases from the first; grading also from the second


KINDS = {  # what an exercise asks of the student; LECTURERS.md lists each exercise's, and at most a third transcribe
    "transcribe": "turns an expression printed in the lesson into code",
    "derive": "works out the code-ready form from the paper's equation, its shapes and units (not printed)",
    "build": "assembles a piece of the method from parts the lesson gave or the student wrote",
    "debug": "finds and fixes a planted bug from what it does to the trained model",
    "outcome": "is judged by what the student's function trains, not by its values",
}


STAGES = ("training", "trials", "rendering")  # the lessons' work that can run a student's functions


@dataclass(frozen=True)
class Edge:
    """A named case the held-out check always tries (an angle at ±π, a batch of one, float32 inputs)."""

    name: str  # what the student reads in the feedback: "a batch of one"
    make_inputs: InputMaker


@dataclass(frozen=True)
class Exercise:
    """One exercise: its lesson and points, where its reference lives, and how to draw test inputs for it."""

    name: str
    lesson: str  # the notebook's stem, e.g. "00_start_here"
    points: int  # what the check cell scores when graded
    reference: str  # "module:function", imported only when checked
    make_inputs: InputMaker  # seeded generator -> keyword arguments
    probe: Callable[[Callable[..., Any], dict], Any] | None = None  # what to compare: (function, inputs) -> value;
    #                                                                 None: the function's return value
    assess: Callable[[dict, Any], Any] | None = None  # the probe's value (trained weights) -> what is compared: run
    #                                                   by the grader, never beside the student's code
    function: str = ""  # the notebook function it checks, when not ``name`` (a second check of one function)
    expected: Any = None  # the probe's value for a right answer, when known without the reference (an outcome)
    planted: bool = False  # a debugging exercise: students get a function with a planted bug, not a solution cell
    cases: int = 20
    edges: tuple[Edge, ...] = ()  # tried after the held-out seed's cases, each judged and reported on its own
    rtol: float = 1e-6
    atol: float = 1e-9
    hint: str = ""
    pipeline: str = ""  # what later in the lesson runs the student's passed function (teaching.mine): one of STAGES
    kind: str = "transcribe"  # one of KINDS: what the exercise asks of the student

    @property
    def function_name(self) -> str:
        return self.function or self.name

    def measure(self, inputs: dict, value: Any) -> Any:
        """What is compared with the expected value: the probe's value, or what :attr:`assess` makes of it."""
        return value if self.assess is None else self.assess(inputs, value)

    def reference_function(self) -> Callable[..., Any]:
        module, _, attr = self.reference.partition(":")
        return getattr(importlib.import_module(module), attr)


def _changed(make: InputMaker, change: Callable[[dict], dict]) -> InputMaker:
    """The inputs ``make`` draws, then changed (an edge case built on the usual ones)."""
    return lambda rng: {**(inputs := make(rng)), **change(inputs)}


def _batch_of_one(inputs: dict) -> dict:
    """Every array or tensor of the inputs cut to its first row."""
    return {name: value[:1] for name, value in inputs.items() if getattr(value, "ndim", 0) >= 1}


def _float32(inputs: dict) -> dict:
    """Every float64 array or tensor of the inputs in single precision."""
    return {name: value.astype(np.float32) if isinstance(value, np.ndarray) else value.float()
            for name, value in inputs.items() if str(getattr(value, "dtype", "")) in ("float64", "torch.float64")}


def _latent_and_velocity(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    return {
        "x": rng.uniform(-0.03, 0.03, size=(batch, 2)),  # latent position, m
        "u": rng.uniform(-0.01, 0.01, size=(batch, 2)),  # reference velocity, m/s
        "dt": float(rng.choice([0.05, 0.5])),  # control and collection periods, s
    }


TRANSITION_MEAN = Exercise(
    name="transition_mean",
    lesson="00_start_here",
    points=1,
    reference="tsnvae_lite.models.transition:transition_mean",
    make_inputs=_latent_and_velocity,
    hint="the plug moves at velocity u for dt seconds.",
    edges=(Edge("a batch of one", _changed(_latent_and_velocity, _batch_of_one)),
           Edge("float32 inputs", _changed(_latent_and_velocity, _float32)),
           Edge("standing still, u = 0", _changed(_latent_and_velocity, lambda i: {"u": 0 * i["u"]}))),
    kind="derive",
)


def _height_map(rng: np.random.Generator) -> dict:
    rows, cols = (int(n) for n in rng.integers(4, 12, size=2))
    shape = (rows, cols) if rng.random() < 0.5 else (int(rng.integers(1, 4)), rows, cols)
    return {
        "height_mm": rng.uniform(-0.2, 1.0, size=shape),  # gel surface pushed toward the camera, mm
        "mm_per_px": (float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.1, 0.4))),  # pixel size along x, y, mm
    }


SURFACE_NORMALS = Exercise(
    pipeline="rendering",
    name="surface_normals",
    lesson="02_gelsight_sensor_model",
    points=2,
    reference="tsnvae_lite.sim.gelsight:surface_normals",
    make_inputs=_height_map,
    hint="a normal stands perpendicular to the surface, leaning against its slope along x and along y, each "
         "slope in metres of height per metre of gel (mind each axis's pixel size, and which axis numpy's "
         "derivative gives first); it has unit length.",
    edges=(Edge("a flat gel", _changed(_height_map, lambda i: {"height_mm": 0 * i["height_mm"]})),
           Edge("the smallest map, 2 x 2 pixels",
                _changed(_height_map, lambda i: {"height_mm": i["height_mm"][..., :2, :2]}))),
    kind="derive",
)


def _normals_and_leds(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 3)), int(rng.integers(2, 6)), int(rng.integers(2, 6)), 3)
    normals = rng.normal(size=shape) * [0.5, 0.5, 1.0]
    normals[..., 2] = np.abs(normals[..., 2]) + 0.1  # facing the camera
    azimuth = rng.uniform(0, 2 * np.pi) + np.arange(3) * 2 * np.pi / 3  # three LEDs, 120 deg apart
    elevation = rng.uniform(np.radians(20), np.radians(60))
    return {
        "normals": normals / np.linalg.norm(normals, axis=-1, keepdims=True),
        "light_dirs": np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                                np.full(3, np.sin(elevation))], axis=-1),
        "light_rgb": rng.uniform(0, 1, size=(3, 3)),  # one colour a LED, relative radiance
        "ambient_rgb": rng.uniform(0, 0.2, size=3),
        "diffuse": float(rng.uniform(0.5, 1.0)),
        "specular": float(rng.uniform(0.0, 0.5)),
        "shininess": float(rng.choice([5.0, 12.0, 30.0])),
    }


SHADE = Exercise(
    pipeline="rendering",
    name="shade",
    lesson="02_gelsight_sensor_model",
    points=3,
    reference="tsnvae_lite.sim.gelsight:shade",
    make_inputs=_normals_and_leds,
    hint="Phong's model: each light adds a diffuse term from the angle between the normal and the light, and a "
         "specular term from the angle between the reflected light and the view; a light behind the surface "
         "adds neither.",
    edges=(Edge("a light grazing a flat gel", _changed(_normals_and_leds, lambda i: {
               "normals": np.broadcast_to([0.0, 0.0, 1.0], i["normals"].shape).copy(),
               "light_dirs": np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])})),
           Edge("no specular term", _changed(_normals_and_leds, lambda i: {"specular": 0.0}))),
)


def _socket_tcp_and_tip(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    tcp = rng.uniform(-0.5, 0.5, size=(batch, 2))  # TCP XY, m
    return {
        "socket_xy": rng.uniform(-0.5, 0.5, size=(batch, 2)),  # target socket axis, m
        "tcp_xy": tcp,
        "tip_xy": tcp + rng.uniform(-0.003, 0.003, size=(batch, 2)),  # plug tip, within the ±3 mm grasp offset
    }


INSERTION_POSITION = Exercise(
    name="insertion_position",
    lesson="01_the_cell",
    points=2,
    reference="tsnvae_lite.sim.cell:insertion_position",
    make_inputs=_socket_tcp_and_tip,
    hint="move the TCP by the vector that carries the tip onto the socket; the tip moves with the TCP.",
    edges=(Edge("a batch of one", _changed(_socket_tcp_and_tip, _batch_of_one)),
           Edge("the tip on the TCP's axis", _changed(_socket_tcp_and_tip, lambda i: {"tip_xy": i["tcp_xy"].copy()}))),
    kind="derive",
)


def _grasps_around_the_socket(rng: np.random.Generator) -> dict:
    """Five grasps of the data protocol (±3 mm) and starts within 10 mm, in the socket's frame (m): the TCP, and the
    plug's tip offset from it by the grasp."""
    starts, offsets = rng.uniform(-0.01, 0.01, size=(5, 2)), rng.uniform(-0.003, 0.003, size=(5, 2))
    return {"socket_xy": np.zeros((5, 2)), "tcp_xy": starts, "tip_xy": starts + offsets}


def _all_inserted(inputs: dict, targets: Any) -> bool:
    """True when physics inserts the plug from every target (else AssertionError with the count)."""
    from tsnvae_lite import insertion_trials

    offsets = inputs["tip_xy"] - inputs["tcp_xy"]
    inserted, worst = insertion_trials.inserted_from(offsets, targets)
    line = (f"{inserted}/{len(offsets)} inserted by the physics, the plug's axis at most {worst:.3f} mm "
            f"from the socket's")
    if inserted < len(offsets):
        raise AssertionError(line)
    print(f"({line})")
    return True


INSERTION_POSITION_INSERTS = Exercise(
    name="insertion_position_inserts",
    function="insertion_position",
    lesson="01_the_cell",
    points=1,
    reference="tsnvae_lite.sim.cell:insertion_position",
    make_inputs=_grasps_around_the_socket,
    assess=_all_inserted,
    expected=True,
    cases=1,
    kind="outcome",
    hint="where your function sends the arm, the plug's tip must land on the socket's axis; if its values did not "
         "match, fix that first.",
)


def _two_gaussians(rng: np.random.Generator) -> dict:
    import torch

    shape = tuple(int(n) for n in rng.integers(1, 5, size=int(rng.integers(1, 3))))
    tensor = lambda a: torch.as_tensor(a, dtype=torch.float64)  # noqa: E731
    return {"mean_q": tensor(rng.normal(0, 2, shape)), "std_q": tensor(rng.uniform(0.05, 3, shape)),
            "mean_p": tensor(rng.normal(0, 2, shape)), "std_p": tensor(rng.uniform(0.05, 3, shape))}


GAUSSIAN_KL = Exercise(
    kind="derive",
    name="gaussian_kl",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.models.distributions:gaussian_kl",
    make_inputs=_two_gaussians,
    hint="derive it from the definition, the expectation under q of the log of the ratio of the two densities; "
         "it is zero for two equal Gaussians, never negative, and is taken element by element, nothing summed.",
    edges=(Edge("two equal Gaussians", _changed(_two_gaussians, lambda i: {"mean_p": i["mean_q"].clone(),
                                                                           "std_p": i["std_q"].clone()})),
           Edge("a std of 1e-4, like sigma_x", _changed(_two_gaussians, lambda i: {"std_q": 0 * i["std_q"] + 1e-4})),
           Edge("float32 tensors", _changed(_two_gaussians, _float32))),
)


def _newtonian_state(rng: np.random.Generator) -> dict:
    batch = int(rng.integers(1, 5))
    trainable = rng.random() < 0.5
    return {
        "x": rng.uniform(-1, 1, size=(batch, 2)),  # latent position
        "v": rng.uniform(-0.1, 0.1, size=(batch, 2)),  # latent velocity
        "u": rng.uniform(-0.05, 0.05, size=(batch, 2)),  # acceleration action
        "dt": float(rng.choice([0.05, 0.5])),
        "a": rng.normal(0, 0.5, size=(batch, 2)) if trainable else 0.0,
        "b": -np.exp(rng.normal(0, 0.5, size=(batch, 2))) if trainable else 0.0,  # B < 0
        "c": np.exp(rng.normal(0, 0.5, size=(batch, 2))) if trainable else 1.0,  # C > 0
    }


NEWTONIAN_TRANSITION_MEAN = Exercise(
    name="newtonian_transition_mean",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.models.transition:newtonian_transition_mean",
    make_inputs=_newtonian_state,
    hint="semi-implicit Euler: the velocity is updated first, from the acceleration the three matrices give, "
         "and the position then moves with the updated velocity, not the old one; return both.",
    edges=(Edge("at rest with no action", _changed(_newtonian_state, lambda i: {"v": 0 * i["v"], "u": 0 * i["u"]})),
           Edge("a batch of one", _changed(_newtonian_state, _batch_of_one))),
)


def _goal_gaussians(rng: np.random.Generator) -> dict:
    inputs = _two_gaussians(rng)
    inputs["sigma_g"] = float(rng.choice([0.15, 1.5, 1.0]))
    return inputs


ADDITIONAL_KL = Exercise(
    pipeline="training",
    name="additional_kl",
    lesson="05_ts_nvae",
    points=2,
    reference="tsnvae_lite.models.tactile:additional_kl",
    make_inputs=_goal_gaussians,
    hint="eq:additional_kl has two terms, one for the posterior and one for the prior, each a KL to the same "
         "zero-mean Gaussian of std sigma_g (in metres); every latent dimension contributes, so a sample gives "
         "one value.",
    edges=(Edge("both already the goal's Gaussian", _changed(_goal_gaussians, lambda i: {
               "mean_q": 0 * i["mean_q"], "mean_p": 0 * i["mean_p"],
               "std_q": 0 * i["std_q"] + i["sigma_g"], "std_p": 0 * i["std_p"] + i["sigma_g"]})),
           Edge("a batch of one", _changed(_goal_gaussians, _batch_of_one))),
)


def _goal_and_latent(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 4)), 2) if rng.random() < 0.5 else (2,)
    return {
        "x_goal": rng.uniform(-0.03, 0.03, size=shape),  # x_g, latent insertion position, m
        "x_now": rng.uniform(-0.03, 0.03, size=shape),  # x_t, latent position now, m
        "alpha": float(rng.choice([0.25, 1.0, 4.0])),  # α, 1/s (paper: 1)
    }


P_CONTROL = Exercise(
    pipeline="trials",
    name="p_control",
    lesson="06_control_vs_cfil",
    points=1,
    reference="tsnvae_lite.control:p_control",
    make_inputs=_goal_and_latent,
    hint="the command points from where the plug is towards the goal and grows with the distance still to go; "
         "α is in 1/s, so the command is a velocity.",
    edges=(Edge("at the goal", _changed(_goal_and_latent, lambda i: {"x_now": i["x_goal"].copy()})),
           Edge("one point, shape (2,)", _changed(_goal_and_latent, lambda i: {"x_goal": i["x_goal"].reshape(-1, 2)[0],
                                                                             "x_now": i["x_now"].reshape(-1, 2)[0]}))),
)


def _rigid(rng: np.random.Generator, reach: float) -> np.ndarray:
    """A random rigid transform: a rotation from a random unit quaternion, a translation within ±reach m."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = rng.uniform(-reach, reach, size=3)
    return T


def _compensation_frames(rng: np.random.Generator) -> dict:
    return {
        "bTg_cf": _rigid(rng, 0.5),  # CFIL's goal for the expert grasp, in the robot base
        "gTm": _rigid(rng, 0.05),  # the tactile sensor in the gripper (the CAD's)
        "mTo_expert": _rigid(rng, 0.01),  # the plug on the gel in the expert's tactile image
        "mTo_current": _rigid(rng, 0.01),  # and in the current one
    }


class _Plant:
    """A synthetic plant for the controller exercise: an ideal arm whose "image" is its position, m."""

    def __init__(self, start: np.ndarray):
        self.xy = np.array(start, float)

    def camera_image(self) -> np.ndarray:
        return self.xy.copy()

    def step(self, velocity_xy: np.ndarray, period: float) -> np.ndarray:
        self.xy = self.xy + np.asarray(velocity_xy, float) * period
        return self.xy


class _Estimator:
    """Reads the synthetic plant's "image" with a fixed offset of the latent's origin, and a fixed goal."""

    def __init__(self, goal: np.ndarray, offset: np.ndarray):
        self.goal_xy, self.offset = np.asarray(goal, float), np.asarray(offset, float)

    def position(self, camera_image: np.ndarray) -> np.ndarray:
        return camera_image + self.offset

    def goal(self, tactile_image: np.ndarray) -> np.ndarray:
        return self.goal_xy


def _approach(rng: np.random.Generator) -> dict:
    from tsnvae_lite.control import ControlConfig

    return {"start": rng.uniform(-0.02, 0.02, size=2), "goal": rng.uniform(-0.02, 0.02, size=2),  # m
            "offset": rng.uniform(-0.01, 0.01, size=2),
            "config": ControlConfig(alpha=float(rng.choice([0.5, 1.0, 8.0])), max_steps=int(rng.choice([5, 200])))}


def _trajectory(function: Callable[..., Any], kwargs: dict) -> dict:
    """Run the loop on a fresh synthetic plant; what it saw, commanded and concluded."""
    done = function(plant=_Plant(kwargs["start"]), estimator=_Estimator(kwargs["goal"], kwargs["offset"]),
                    tactile_image=np.zeros((1, 1, 3), np.uint8), config=kwargs["config"])
    return {"the latent x_t of every step": np.asarray(done.latent), "the commands u_t": np.asarray(done.commands),
            "converged": float(done.converged), "seconds": done.seconds}


CONTROL_LOOP = Exercise(
    pipeline="trials",
    name="control_loop",
    lesson="06_control_vs_cfil",
    points=3,
    reference="tsnvae_lite.control:run",
    make_inputs=_approach,
    probe=_trajectory,
    hint="read x_g once; each step read x_t from a fresh image and test the stopping rule before commanding; "
         "cap the command's speed; seconds counts the commands sent, at the control period.",
    edges=(Edge("starting where the latent goal is", _changed(_approach, lambda i: {"start": i["goal"] - i["offset"]})),
           Edge("one step allowed", _changed(_approach, lambda i: {"config": replace(i["config"], max_steps=1)}))),
    kind="build",
)


def _rigid_transform(rng: np.random.Generator) -> dict:
    return {"T": _rigid(rng, float(rng.choice([0.01, 0.5])))}  # a sensor or plug pose (cm), or the arm's (m)


INVERT = Exercise(
    name="invert",
    lesson="06_control_vs_cfil",
    points=2,
    reference="tsnvae_lite.baselines.compensation:invert",
    make_inputs=_rigid_transform,
    hint="a rotation's inverse is its transpose, and the translation must be undone in the inverted frame; "
         "build the 4x4 from those two parts rather than calling a general matrix inverse.",
    edges=(Edge("the identity", lambda rng: {"T": np.eye(4)}),
           Edge("a pure translation",
                _changed(_rigid_transform, lambda i: {"T": np.block([[np.eye(3), i["T"][:3, 3:]],
                                                                     [np.zeros((1, 3)), np.ones((1, 1))]])}))),
    kind="derive",
)


COMPENSATED_GOAL = Exercise(
    name="compensated_goal",
    lesson="06_control_vs_cfil",
    points=3,
    reference="tsnvae_lite.baselines.compensation:compensated_goal",
    make_inputs=_compensation_frames,
    hint="follow eq:calc_bTo, then eq:coordinate_transformation: first place the socket in the base frame from the "
         "demonstration, then ask where the gripper must go so that the plug, held as it is now, lands on it; "
         "the order of the products matters.",
    edges=(Edge("the plug held as the expert held it",
                _changed(_compensation_frames, lambda i: {"mTo_current": i["mTo_expert"].copy()})),
           Edge("every frame the identity",
                lambda rng: {name: np.eye(4) for name in ("bTg_cf", "gTm", "mTo_expert", "mTo_current")})),
    kind="derive",
)


def _joint_angles(rng: np.random.Generator) -> dict:
    from tsnvae_lite.sim.arm import HOME_Q, JOINT_LIMITS

    near_home = rng.random() < 0.5  # half near the tool-down pose the cell uses, half anywhere in the limits
    q = HOME_Q + rng.normal(0, 0.3, 6) if near_home else rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1])
    return {"q": q}  # rad, shoulder pan to wrist 3


DH_FORWARD = Exercise(
    name="dh_forward",
    lesson="01_the_cell",
    points=3,
    reference="tsnvae_lite.sim.arm:dh_forward",
    make_inputs=_joint_angles,
    hint="one 4x4 transform a joint, chained from the base in the Denavit–Hartenberg convention: the joint's "
         "rotation about z, the offsets along z and along x from the arm's table, then the twist about x.",
    edges=(Edge("every joint at zero", lambda rng: {"q": np.zeros(6)}),
           Edge("joints at ±π", lambda rng: {"q": np.array([np.pi, -np.pi, np.pi, -np.pi, np.pi, -np.pi])})),
    kind="build",
)


def _gaussian_with_noise(rng: np.random.Generator) -> dict:
    import torch

    shape = tuple(int(n) for n in rng.integers(16, 48, size=int(rng.integers(1, 3))))  # enough draws to test
    return {"mean": torch.tensor(rng.normal(0, 1, shape), requires_grad=True),
            "std": torch.tensor(rng.uniform(0.1, 2.0, shape), requires_grad=True),
            "generator": torch.Generator().manual_seed(int(rng.integers(2 ** 31)))}


def _draws_and_gradients(function: Callable[..., Any], kwargs: dict) -> dict:
    """The draw, the gradients of its sum (None where none flows), and two more draws: from the same generator
    state, and from another seed."""
    import torch

    start = kwargs["generator"].get_state()
    draw = function(**kwargs)
    flows = isinstance(draw, torch.Tensor) and draw.requires_grad
    by_mean, by_std = torch.autograd.grad(draw.sum(), [kwargs["mean"], kwargs["std"]], allow_unused=True) \
        if flows else (None, None)
    mean, std = kwargs["mean"].detach(), kwargs["std"].detach()
    return {"draw": draw, "by_mean": by_mean, "by_std": by_std,
            "again": function(mean, std, torch.Generator().set_state(start)),
            "other": function(mean, std, torch.Generator().manual_seed(kwargs["generator"].initial_seed() + 1))}


def _what_any_right_draw_does(inputs: dict, value: dict) -> dict:
    """What holds for every right draw, whatever way it draws its noise: its shape, its gradients, its noise
    standard normal (within 5 standard errors), and the generator alone deciding it."""
    array = lambda v: None if v is None else np.asarray(v.detach() if hasattr(v, "detach") else v, float)  # noqa: E731
    mean, std = array(inputs["mean"]), array(inputs["std"])
    draw, by_mean, by_std = (array(value.get(k)) for k in ("draw", "by_mean", "by_std"))
    if draw is None or draw.shape != mean.shape:
        return {"the draw's shape": np.array(np.shape(draw))}
    noise = (draw - mean) / std
    close = lambda a, b: a is not None and b is not None and a.shape == b.shape and np.allclose(a, b)  # noqa: E731
    return {"the draw's shape": np.array(draw.shape),
            "its gradient with respect to the mean is 1 everywhere": close(by_mean, np.ones_like(mean)),
            "its gradient with respect to the std is its noise, (draw - mean) / std": close(by_std, noise),
            "its noise has mean 0": bool(abs(noise.mean()) < 5 / np.sqrt(noise.size)),
            "its noise has std 1": bool(abs(noise.std() - 1) < 5 / np.sqrt(2 * noise.size)),
            "the same generator state gives the same draw": close(array(value.get("again")), draw),
            "another seed gives another draw": not close(array(value.get("other")), draw)}


RSAMPLE = Exercise(
    name="rsample",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.models.distributions:rsample",
    make_inputs=_gaussian_with_noise,
    probe=_draws_and_gradients,
    assess=_what_any_right_draw_does,
    hint="draw the noise from the generator with the mean's shape and dtype, then build the sample from it; "
         "the training needs the gradient with respect to both the mean and the std.",
    edges=(Edge("a single value", _changed(_gaussian_with_noise, lambda i: {
               "mean": i["mean"].detach().reshape(-1)[:1].requires_grad_(),
               "std": i["std"].detach().reshape(-1)[:1].requires_grad_()})),),
    kind="derive",
)


def _small_model_step(rng: np.random.Generator) -> dict:
    """A seed for a fresh small model, a batch of random images and actions, and the step's generator."""
    import torch

    from tsnvae_lite.models.base import Batch

    sequences, steps = int(rng.integers(1, 3)), int(rng.integers(2, 4))
    return {"seed": int(rng.integers(2 ** 31)),
            "batch": Batch(torch.tensor(rng.uniform(0, 1, (sequences, steps + 1, 3, 64, 64))),
                           torch.tensor(rng.uniform(-1, 1, (sequences, steps, 2)))),
            "generator": torch.Generator().manual_seed(int(rng.integers(2 ** 31)))}


def _after_one_step(function: Callable[..., Any], kwargs: dict) -> dict:
    """One step of ``function`` on a fresh small model whose gradients hold a previous step's (stale) values, with
    a fresh Adam: the loss it returned and every weight after the step."""
    import torch

    from tsnvae_lite import models
    from tsnvae_lite.teaching import small_model

    torch.manual_seed(kwargs["seed"])
    model = models.build(small_model.model_config()).double()
    for weight in model.parameters():
        weight.grad = torch.ones_like(weight)  # what the last step left behind
    optimizer = torch.optim.Adam(model.parameters(), lr=small_model.LEARNING_RATE)
    returned = function(model, optimizer, kwargs["batch"], kwargs["generator"])
    loss = returned[0] if isinstance(returned, tuple) else returned
    return {"the loss it returned": loss,
            "the weights after the step": torch.cat([w.detach().reshape(-1) for w in model.parameters()])}


TRAINING_STEP = Exercise(
    name="training_step",
    lesson="03_newtonian_vae",
    points=2,
    reference="tsnvae_lite.train:training_step",
    make_inputs=_small_model_step,
    probe=_after_one_step,
    cases=3,
    pipeline="training",
    kind="build",
    hint="the model gives the loss of the batch and its terms; the optimiser moves the weights by the gradient of "
         "that loss alone, so nothing left from an earlier step may take part; return what the step was taken on.",
    edges=(Edge("a batch of one", _changed(_small_model_step, lambda i: {"batch": type(i["batch"])(
               i["batch"].camera[:1], i["batch"].action[:1])})),),
)


def _slopes_and_steps(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 4)), 2) if rng.random() < 0.5 else (2,)
    return {"slope": rng.uniform(-2, 3, size=shape),  # latent metres per true metre
            "step": rng.uniform(-0.005, 0.005, size=shape),  # one step of a walk, m
            "sigma_x": float(rng.choice([1.0, 1e-2, 1e-4]))}  # m


SCALE_COST = Exercise(
    name="scale_cost",
    lesson="04_sigma_x_failure",
    points=2,
    reference="tsnvae_lite.models.transition:scale_cost",
    make_inputs=_slopes_and_steps,
    kind="derive",
    hint="where does the latent put the next frame, and where does the transition prior expect it? The KL between "
         "two Gaussians of the same std depends only on the gap between their means, in units of that std.",
    edges=(Edge("a latent in metres, slope 1",
                _changed(_slopes_and_steps, lambda i: {"slope": np.ones_like(i["slope"])})),
           Edge("a flipped axis, slope -1",
                _changed(_slopes_and_steps, lambda i: {"slope": -np.ones_like(i["slope"])})),
           Edge("sigma_x = 1 m", _changed(_slopes_and_steps, lambda i: {"sigma_x": 1.0}))),
)


def _insertion_predictions(rng: np.random.Generator) -> dict:
    episodes, dim = int(rng.integers(1, 8)), int(rng.choice([2, 3]))
    truth = rng.uniform(-0.003, 0.003, size=(episodes, dim))  # true insertion positions, m (and rad)
    slope, intercept = rng.uniform(0.5, 2, size=dim) * rng.choice([-1, 1], size=dim), rng.uniform(-0.01, 0.01, size=dim)
    predicted = (truth + rng.normal(0, 0.0005, size=truth.shape)) * slope + intercept  # E[p(x_g|z)], latent units
    return {"insertion_latent": predicted, "insertion_true": truth, "slope": slope.tolist(),
            "intercept": intercept.tolist()}


INSERTION_ERRORS_MM = Exercise(
    name="insertion_errors_mm",
    lesson="05_ts_nvae",
    points=2,
    reference="tsnvae_lite.latent_metrics:insertion_errors_mm",
    make_inputs=_insertion_predictions,
    kind="derive",
    hint="the fitted line maps the robot's metres to the latent; go the other way, then measure a distance in the "
         "plane only (a yaw is no length), in the unit asked for.",
    edges=(Edge("one episode", _changed(_insertion_predictions, _batch_of_one)),
           Edge("a perfect prediction", _changed(_insertion_predictions, lambda i: {
               "insertion_latent": i["insertion_true"] * i["slope"] + i["intercept"]}))),
)


def _fresh_ts_nvae(rng: np.random.Generator, variant: str = ""):
    """A fresh TS-NVAE in float64 (:func:`_fresh_model`): ``variant``, else with the additional KL or without."""
    from tsnvae_lite import methods, models

    variant = variant or ("ts-nvae" if rng.random() < 0.6 else "ts-nvae-noaddkl")
    return _fresh_model(rng, models.variant(variant, camera_warp=0.0, **methods.PAPER_CAMERA))


def _tactile_images(rng: np.random.Generator, config, episodes: int):
    import torch

    return torch.tensor(rng.normal(0, 1, (episodes, config.tactile_channels, config.tactile_size, config.tactile_size)))


def _lz_noise(rng: np.random.Generator, config, episodes: int):
    """The noise of eq:Lz's two draws: z from q(z|I_z), then x_g from p(x_g|z)."""
    import torch

    from tsnvae_lite.models.tactile import LzNoise

    return LzNoise(torch.tensor(rng.normal(size=(episodes, config.z_dim))),
                   torch.tensor(rng.normal(size=(episodes, config.latent_dim))))


def _tactile_branch_and_goal(rng: np.random.Generator, variant: str = "") -> dict:
    """A fresh TS-NVAE's tactile branch (with the additional KL or without), random tactile and goal images, a
    camera reading q(x_g|I_g) and the noise of eq:Lz's two draws, all in float64."""
    import torch

    model = _fresh_ts_nvae(rng, variant)
    config, episodes = model.config, int(rng.integers(1, 4))
    return {"branch": model.tactile_branch,
            "tactile": _tactile_images(rng, config, episodes),
            "image_goal": torch.tensor(rng.uniform(0, 1, (episodes, 3, 64, 64))),
            "q_goal": (torch.tensor(rng.normal(0, 0.2, (episodes, config.latent_dim))),
                       torch.tensor(rng.uniform(0.05, 0.5, (episodes, config.latent_dim)))),
            "camera_nll": model.camera_nll,
            "noise": _lz_noise(rng, config, episodes)}


TS_NVAE_LZ = Exercise(
    name="ts_nvae_lz",
    lesson="05_ts_nvae",
    points=3,
    reference="tsnvae_lite.models.tactile:lz",
    make_inputs=_tactile_branch_and_goal,
    cases=4,
    rtol=1e-10,
    atol=1e-8,
    pipeline="training",
    kind="derive",
    hint="read eq:Lz from the inside out: which distribution is each of its two draws from, and which image does "
         "each reconstruction term score? A KL points from the camera's reading to the tactile prediction; the "
         "additional KL belongs in the terms only when the branch has it.",
    edges=(Edge("one episode", _changed(_tactile_branch_and_goal, lambda i: {
               "tactile": i["tactile"][:1], "image_goal": i["image_goal"][:1],
               "q_goal": tuple(q[:1] for q in i["q_goal"]),
               "noise": type(i["noise"])(i["noise"].z[:1], i["noise"].goal[:1])})),
           Edge("a branch without the additional KL", lambda rng: _tactile_branch_and_goal(rng, "ts-nvae-noaddkl"))),
)


def _episodes_and_noise(rng: np.random.Generator, variant: str = "") -> dict:
    """A fresh TS-NVAE (with the additional KL or without), a batch of random episodes with their tactile images,
    the posterior of every frame and the noise of one estimate of the objective, all in float64."""
    import torch

    from tsnvae_lite.models.base import Batch
    from tsnvae_lite.models.tsnvae import ObjectiveNoise

    model = _fresh_ts_nvae(rng, variant)
    config, (sequences, steps) = model.config, (int(rng.integers(1, 3)), int(rng.integers(2, 4)))
    camera = torch.tensor(rng.uniform(0, 1, (sequences, steps + 1, 3, 64, 64)))
    tactile = _tactile_images(rng, config, sequences)
    with torch.no_grad():
        posterior = model.camera_posterior_of(camera)
    noise = ObjectiveNoise(_transition_noise(rng, sequences, steps, config.latent_dim),
                           _lz_noise(rng, config, sequences))
    return {"model": model, "batch": Batch(camera, torch.tensor(rng.uniform(-1, 1, (sequences, steps, 2))), tactile),
            "posterior": posterior, "noise": noise}


TS_NVAE_OBJECTIVE = Exercise(
    name="ts_nvae_objective",
    lesson="05_ts_nvae",
    points=2,
    reference="tsnvae_lite.models.tsnvae:objective",
    make_inputs=_episodes_and_noise,
    cases=3,
    rtol=1e-10,
    atol=1e-8,
    pipeline="training",
    kind="build",
    hint="the two losses share the camera's posterior; which frame of an episode is its goal image, and so which of "
         "the posterior's frames is the camera's reading of it? The objective is one number, built from every term.",
    edges=(Edge("a variant without the additional KL", lambda rng: _episodes_and_noise(rng, "ts-nvae-noaddkl")),),
)


def _latent_and_truth(rng: np.random.Generator) -> dict:
    episodes, frames = int(rng.integers(2, 6)), int(rng.integers(2, 8))
    position = rng.uniform(-0.02, 0.02, size=(episodes, frames, 2))  # true TCP XY, m
    scale = rng.uniform(-2, 2, size=2)  # a latent may be flipped or scaled along each axis
    latent = position * scale + rng.normal(0, 0.002, size=position.shape) + rng.uniform(-1, 1, size=2)
    return {"latent": latent, "position": position}


FIT_AXES = Exercise(
    kind="derive",
    name="fit_axes",
    lesson="04_sigma_x_failure",
    points=3,
    reference="tsnvae_lite.latent_metrics:fit_axes",
    make_inputs=_latent_and_truth,
    hint="flatten episodes and frames together; per axis, r and the least-squares line use the values minus "
         "their means; return three lists (r, slope, intercept) of plain floats, one value an axis.",
    edges=(Edge("a latent exactly on a line",
                _changed(_latent_and_truth, lambda i: {"latent": i["position"] * [1.5, 0.5] + 0.2})),
           Edge("a flipped axis",
                _changed(_latent_and_truth, lambda i: {"latent": i["position"] * [-1.0, 1.0] + 0.01})),
           Edge("one episode", _changed(_latent_and_truth, _batch_of_one))),
)


def _images_and_means(rng: np.random.Generator) -> dict:
    import torch

    shape = (int(rng.integers(1, 4)), 3, int(rng.integers(2, 6)), int(rng.integers(2, 6)))
    std = float(rng.choice([1.0, 0.1])) if rng.random() < 0.5 else torch.tensor(rng.uniform(0.05, 1.5, shape))
    return {"x": torch.tensor(rng.uniform(0, 1, shape)), "mean": torch.tensor(rng.uniform(0, 1, shape)), "std": std}


GAUSSIAN_LOG_LIKELIHOOD = Exercise(
    kind="derive",
    name="gaussian_log_likelihood",
    lesson="05_ts_nvae",
    points=2,
    reference="tsnvae_lite.models.distributions:gaussian_log_likelihood",
    make_inputs=_images_and_means,
    hint="log of the normal density, element by element, nothing summed; std may be a number or a tensor.",
    edges=(Edge("x at the mean", _changed(_images_and_means, lambda i: {"x": i["mean"].clone()})),
           Edge("a std of 1e-4 as a plain number", _changed(_images_and_means, lambda i: {"std": 1e-4}))),
)


def _command_and_limit(rng: np.random.Generator) -> dict:
    return {"u": rng.normal(0, 0.05, size=2), "max_speed": float(rng.choice([0.01, 0.05, 0.2]))}  # m/s


LIMIT_SPEED = Exercise(
    pipeline="trials",
    name="limit_speed",
    lesson="06_control_vs_cfil",
    points=1,
    reference="tsnvae_lite.control:limit_speed",
    make_inputs=_command_and_limit,
    hint="a command already slow enough is returned as it is; a faster one keeps its direction.",
    edges=(Edge("a command of zero", _changed(_command_and_limit, lambda i: {"u": np.zeros(2)})),
           Edge("exactly at the limit",
                _changed(_command_and_limit, lambda i: {"u": np.array([0.6, -0.8]) * i["max_speed"]})),
           Edge("a tiny command, 1e-9 m/s", _changed(_command_and_limit, lambda i: {"u": np.array([1e-9, 0.0])}))),
    kind="derive",
)


def _transition_noise(rng: np.random.Generator, sequences: int, steps: int, dim: int):
    """Seeded noise of one L_x estimate: every transition decoded, or a random few a sequence."""
    import torch

    from tsnvae_lite.models.base import TransitionNoise

    decoded = steps if rng.random() < 0.5 else int(rng.integers(1, steps))
    return TransitionNoise(torch.tensor(rng.normal(size=(sequences, steps + 1, dim))),
                           torch.tensor(rng.normal(size=(sequences, steps, dim))),
                           torch.tensor(np.argsort(rng.random((sequences, steps)), 1)[:, :decoded]))


def _fresh_model(rng: np.random.Generator, config):
    """A freshly initialised model of ``config``, seeded, in float64: at initialisation the decoder barely depends
    on its latent, and only double precision tells which draw it decoded."""
    import torch

    from tsnvae_lite import models

    torch.manual_seed(int(rng.integers(2 ** 31)))
    return models.build(config).double()


def _model_and_batch(rng: np.random.Generator) -> dict:
    """A camera-only TS-NVAE, a batch of random images and actions, the posterior of its frames and the noise."""
    import torch

    from tsnvae_lite.models.base import Batch
    from tsnvae_lite.teaching import small_model

    model = _fresh_model(rng, small_model.model_config(sigma_x=float(rng.choice([1e-4, 1e-3]))))
    sequences, steps = int(rng.integers(1, 3)), int(rng.integers(2, 5))
    camera = torch.tensor(rng.uniform(0, 1, (sequences, steps + 1, 3, 64, 64)))
    action = torch.tensor(rng.uniform(-1, 1, (sequences, steps, 2)))  # internal units / s
    with torch.no_grad():
        posterior = model.camera_posterior_of(camera)
    return {"model": model, "batch": Batch(camera, action), "posterior": posterior,
            "noise": _transition_noise(rng, sequences, steps, model.config.latent_dim)}


def _one_sequence(inputs: dict) -> dict:
    batch, noise = inputs["batch"], inputs["noise"]
    return {"batch": type(batch)(batch.camera[:1], batch.action[:1]),
            "posterior": tuple(p[:1] for p in inputs["posterior"]),
            "noise": type(noise)(noise.posterior[:1], noise.prior[:1], noise.decoded[:1])}


TS_NVAE_LX = Exercise(
    kind="build",
    name="ts_nvae_lx",
    lesson="04_sigma_x_failure",
    points=3,
    reference="tsnvae_lite.models.tsnvae:lx",
    make_inputs=_model_and_batch,
    cases=4,
    rtol=1e-10,
    atol=1e-8,
    pipeline="training",
    hint="each expectation of eq:Lx is one draw built from the noise given; the image term is of the prior's draw, "
         "only for the transitions the noise names as decoded, and a sum over a few of H transitions must estimate "
         "the sum over all of them; both terms sum over transitions and dimensions before the mean over sequences.",
    edges=(Edge("one sequence", _changed(_model_and_batch, _one_sequence)),),
)


def _data_seed(rng: np.random.Generator) -> dict:
    return {"seed": int(rng.integers(0, 1000))}


def _trained_weights(function: Callable[..., Any], kwargs: dict) -> dict:
    """Train the small model with ``function`` as L_x; its weights."""
    from tsnvae_lite.teaching import small_model

    return small_model.train_weights(function, kwargs["seed"])


def _latent_meets_bars(kwargs: dict, weights: dict) -> bool:
    """True when the latent of the model with ``weights`` meets the bars (else AssertionError with the figures)."""
    from tsnvae_lite.teaching import small_model

    figures = small_model.measure(weights, kwargs["seed"])
    if not small_model.meets_bars(figures):
        raise AssertionError(small_model.judged(figures))
    print(f"({small_model.judged(figures)})")
    return True


def _trains_a_latent(name: str, points: int, hint: str, **fields) -> Exercise:
    """An outcome-graded L_x exercise (lesson 04): the function trains the small model, and its latent is judged."""
    return Exercise(name=name, lesson="04_sigma_x_failure", points=points, reference="tsnvae_lite.models.tsnvae:lx",
                    make_inputs=_data_seed, probe=_trained_weights, assess=_latent_meets_bars, expected=True, cases=1,
                    hint=hint, **fields)


TS_NVAE_LX_TRAINS = _trains_a_latent(
    "ts_nvae_lx_trains", 2, function="ts_nvae_lx", kind="outcome",
    hint="a loss that matches the reference on the seeded batches trains this latent; if yours did not match, "
         "fix that first.")
DEBUGGED_LX = _trains_a_latent(
    "debugged_lx", 3, planted=True, kind="debug",
    hint="read each line against eq:Lx and eq:transition_prior, and ask of every number what unit it is in.")


def _poses_across_the_wrap(rng: np.random.Generator) -> dict:
    shape = (int(rng.integers(1, 4)), 3) if rng.random() < 0.5 else (3,)
    low, high = [-0.03, -0.03, -np.pi], [0.03, 0.03, np.pi]  # m, m, rad: yaws anywhere, so differences pass ±π
    return {"x_goal": rng.uniform(low, high, size=shape), "x_now": rng.uniform(low, high, size=shape)}


POSE_ERROR = Exercise(
    pipeline="trials",
    name="pose_error",
    lesson="07_beyond_full_pose",
    points=2,
    reference="tsnvae_lite.control:pose_error",
    make_inputs=_poses_across_the_wrap,
    hint="the difference of two poses; only the yaw is an angle, and an angle's difference goes the short way "
         "round, into [-π, π); X and Y are lengths and are not wrapped.",
    edges=(Edge("yaws exactly half a turn apart, +π", lambda rng: {"x_goal": np.array([0.01, 0.0, np.pi / 2]),
                                                                        "x_now": np.array([0.0, 0.01, -np.pi / 2])}),
           Edge("yaws exactly half a turn apart, −π", lambda rng: {"x_goal": np.array([0.0, 0.0, -np.pi / 2]),
                                                                        "x_now": np.array([0.0, 0.0, np.pi / 2])}),
           Edge("the same pose", _changed(_poses_across_the_wrap, lambda i: {"x_now": i["x_goal"].copy()}))),
    kind="derive",
)


def _nominal_and_pose(rng: np.random.Generator) -> dict:
    return {"nominal": _rigid(rng, 0.03),  # the plug on the gel for the nominal grasp (the CAD's), m
            "pose": np.array([rng.uniform(-5, 5), rng.uniform(-30, 30), rng.uniform(-0.35, 0.35)])}  # mm, mm, rad


TURNED_POSE = Exercise(
    name="turned_pose",
    lesson="07_beyond_full_pose",
    points=3,
    reference="tsnvae_lite.baselines.tactile_pose:turned_pose",
    make_inputs=_nominal_and_pose,
    hint="the plug turns about its own z axis, not the base's: think on which side of the product a turn in "
         "the body's frame goes; then the translation's x and y come from the pose (metres), its height stays.",
    edges=(Edge("no turn", _changed(_nominal_and_pose, lambda i: {"pose": i["pose"] * [1, 1, 0]})),
           Edge("half a turn", _changed(_nominal_and_pose, lambda i: {"pose": i["pose"] * [1, 1, 0] + [0, 0, np.pi]}))),
    kind="derive",
)


EXERCISES: tuple[Exercise, ...] = (
    TRANSITION_MEAN,
    INSERTION_POSITION,
    INSERTION_POSITION_INSERTS,
    DH_FORWARD,
    SURFACE_NORMALS,
    SHADE,
    GAUSSIAN_KL,
    RSAMPLE,
    NEWTONIAN_TRANSITION_MEAN,
    TRAINING_STEP,
    SCALE_COST,
    FIT_AXES,
    TS_NVAE_LX,
    TS_NVAE_LX_TRAINS,
    DEBUGGED_LX,
    GAUSSIAN_LOG_LIKELIHOOD,
    ADDITIONAL_KL,
    TS_NVAE_LZ,
    TS_NVAE_OBJECTIVE,
    INSERTION_ERRORS_MM,
    P_CONTROL,
    LIMIT_SPEED,
    CONTROL_LOOP,
    INVERT,
    COMPENSATED_GOAL,
    POSE_ERROR,
    TURNED_POSE,
)


def exercise_table() -> str:
    """LECTURERS.md's table of the exercises: lesson, points, what each asks (:data:`KINDS`), which of the lesson's
    later work (:data:`STAGES`) runs the student's function, and the count of transcriptions."""
    rows = ["| exercise | lesson | points | kind: the student... | the lesson's later work that runs it |",
            "|---|---|---|---|---|"]
    rows += [f"| `{e.name}` | `{e.lesson}` | {e.points} | {e.kind}: {KINDS[e.kind]} | {e.pipeline} |"
             for e in EXERCISES]
    transcribed = sum(e.kind == "transcribe" for e in EXERCISES)
    return "\n".join(rows) + f"\n\n{len(EXERCISES)} exercises, {transcribed} of them transcriptions."


@dataclass(frozen=True)
class Question:
    """An open question: a markdown answer a lecturer reads and scores by the rubric in its solution."""

    name: str  # the answer cell says <!-- question: NAME -->
    lesson: str
    points: int


QUESTIONS: tuple[Question, ...] = (
    Question("catch_range_prediction", "01_the_cell", 3),
    Question("template_prediction", "02_gelsight_sensor_model", 3),
    Question("nvae_latent_control", "03_newtonian_vae", 3),
    Question("sigma_x_prediction", "04_sigma_x_failure", 3),
    Question("planted_bug_row", "04_sigma_x_failure", 2),
    Question("insertion_frames_prediction", "05_ts_nvae", 2),
    Question("additional_kl_role", "05_ts_nvae", 3),
    Question("cfil_trials_prediction", "06_control_vs_cfil", 3),
    Question("template_error_share", "06_control_vs_cfil", 2),
    Question("yaw_reader_prediction", "07_beyond_full_pose", 3),
)

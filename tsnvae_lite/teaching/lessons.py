"""The kit's lessons, in the order they are taught."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Lesson:
    stem: str
    title: str
    teaches: str

    def path(self, folder: str = "notebooks") -> Path:
        return ROOT / folder / f"{self.stem}.ipynb"

    @property
    def available(self) -> bool:
        return self.path("solutions").exists()


LESSONS = (
    Lesson("00_start_here", "Start here", "what the kit teaches, the environment check, how exercises work"),
    Lesson("01_the_cell", "The simulated cell", "UR5e, gripper, GelSight finger, USB plug and hub; the data protocol; insertion by physics"),
    Lesson("02_gelsight_sensor_model", "The GelSight sensor model", "from the plug pressed into the gel to a tactile image"),
    Lesson("03_newtonian_vae", "The NewtonianVAE baseline", "a latent space with Newtonian dynamics, and what goes wrong on this task"),
    Lesson("04_sigma_x_failure", "Why sigma_x = 1 fails", "the transition uncertainty pins the latent to metres"),
    Lesson("05_ts_nvae", "TS-NVAE", "the tactile branch and the domain-knowledge KLs"),
    Lesson("06_control_vs_cfil", "Proportional control versus CFIL", "positioning in the latent space, judged by insertion"),
)


def table() -> str:
    """A markdown table of the lessons, marking those not yet in this copy of the kit."""
    rows = ["| notebook | lesson | what it teaches |", "|---|---|---|"]
    for lesson in LESSONS:
        name = f"`{lesson.stem}`" if lesson.available else f"`{lesson.stem}` (not in this version yet)"
        rows.append(f"| {name} | {lesson.title} | {lesson.teaches} |")
    return "\n".join(rows)

"""Teaching tools: exercise checks and the student-notebook generator."""

from tsnvae_lite.teaching.catalogue import EXERCISES, Exercise
from tsnvae_lite.teaching.exercises import check

__all__ = ["EXERCISES", "Exercise", "check"]

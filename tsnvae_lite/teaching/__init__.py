"""Teaching tools: exercise checks and the student-notebook generator."""

from tsnvae_lite.teaching.exercises import Exercise, check, register

__all__ = ["Exercise", "check", "register"]

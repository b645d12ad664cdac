"""The world models: NewtonianVAE and Tactile-Sensitive NewtonianVAE."""

"""gamma_jax: articulation modeling and manipulation (GAMMA, ICRA 2024) in JAX + MuJoCo/MJX."""

__version__ = "0.1.0"

"""Tests of gamma_jax.cli."""

"""Tests of gamma_jax.grasp."""

"""Tests of gamma_jax.configs."""

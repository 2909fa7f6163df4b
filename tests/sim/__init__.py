"""Tests of gamma_jax.sim."""

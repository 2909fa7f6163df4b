"""Tests of gamma_jax.training."""

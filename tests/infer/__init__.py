"""Tests of gamma_jax.infer."""

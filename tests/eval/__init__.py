"""Tests of gamma_jax.eval."""

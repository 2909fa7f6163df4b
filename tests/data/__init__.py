"""Tests of gamma_jax.data."""

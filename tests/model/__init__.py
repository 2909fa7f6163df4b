"""Tests of gamma_jax.model."""

"""Tests of gamma_jax.manip."""

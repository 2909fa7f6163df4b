"""Tests of gamma_jax.objects."""

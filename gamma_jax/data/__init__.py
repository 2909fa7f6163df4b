"""Datasets of labelled partial clouds: splits by seed, sharded resumable generation, loading."""

"""Articulated objects: PartNet-Mobility reader, procedural generator, MJCF conversion."""

from gamma_jax.objects.types import (
    ALL_CATEGORIES,
    TRAINING_CATEGORIES,
    UNSEEN_CATEGORIES,
    ArticulatedObject,
    Joint,
    Link,
    Piece,
)

__all__ = [
    "ALL_CATEGORIES",
    "TRAINING_CATEGORIES",
    "UNSEEN_CATEGORIES",
    "ArticulatedObject",
    "Joint",
    "Link",
    "Piece",
]

"""python-fcl collision world of the cell, swept checks along paths."""

from lvibra.collision.sweep import DEFAULT_SPACING, PathCheck, check_line
from lvibra.collision.world import CollisionWorld, Contact

__all__ = ["DEFAULT_SPACING", "CollisionWorld", "Contact", "PathCheck", "check_line"]

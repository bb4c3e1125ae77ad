"""Motion data: the ``Motion`` type, BVH files, mapping rigs onto the game skeleton and the
multilevel B-spline that displacement maps are made of.

Conventions (units, axes, shapes, quaternion order) are those of :mod:`clonemotion.kinematics`.
"""

from clonemotion.motion.bvh import (
    UNITS_M,
    BVHFile,
    format_bvh,
    guess_unit,
    load_bvh,
    parse_bvh,
    read_bvh,
    write_bvh,
)
from clonemotion.motion.mba import multilevel_bspline
from clonemotion.motion.motion import Motion
from clonemotion.motion.rigs import RIGS, MappedMotion, map_to_game, normalise_name

__all__ = [
    "RIGS",
    "UNITS_M",
    "BVHFile",
    "MappedMotion",
    "Motion",
    "format_bvh",
    "guess_unit",
    "load_bvh",
    "map_to_game",
    "multilevel_bspline",
    "normalise_name",
    "parse_bvh",
    "read_bvh",
    "write_bvh",
]

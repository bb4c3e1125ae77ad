"""A player's (or a dancer's) body: the segment lengths the game skeleton needs.

Made from a stature by anthropometric ratios (Drillis & Contini 1966, the segment lengths as
fractions of standing height H that biomechanics textbooks tabulate) or from measured lengths
(the body calibration). Either way it is checked: a body no person could have — a zero,
negative or non-finite length, a segment out of all proportion to the others — is refused with
:class:`~clonemotion.errors.BodyError` saying which segment and what a person's would be.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from clonemotion.errors import BodyError
from clonemotion.kinematics.game import game_skeleton
from clonemotion.kinematics.skeleton import Skeleton

MIN_STATURE_M = 0.9
MAX_STATURE_M = 2.5

# Segment lengths as fractions of stature H (Drillis & Contini): upper arm 0.186 H, forearm
# 0.146 H, hand 0.108 H, thigh 0.245 H, shank 0.246 H, shoulder width 0.259 H, hip width 0.191 H
# (of which the hip joint centres are about half apart), foot 0.152 H (ankle to the ball of the
# foot about 0.6 of it). The trunk from hip joints to the shoulder line is 0.288 H, the neck
# 0.030 H, neck to skull base 0.070 H and skull base to crown 0.076 H: with the ankle at half
# the foot's length above the floor, the ratios add up to exactly one stature.
RATIOS: Mapping[str, float] = {
    "spine_m": 0.288, "neck_m": 0.030, "head_m": 0.070, "head_top_m": 0.076,
    "upper_arm_m": 0.186, "forearm_m": 0.146, "hand_m": 0.108,
    "thigh_m": 0.245, "shin_m": 0.246, "foot_m": 0.090,
    "shoulder_width_m": 0.210, "hip_width_m": 0.105,
}
# A measured segment may be this many times its share of the stature, and no more or less.
PROPORTION_LIMITS = (0.5, 1.6)


@dataclass(frozen=True)
class Body:
    """Segment lengths in metres; widths are between the two shoulder (hip) joints."""

    spine_m: float
    neck_m: float
    head_m: float
    head_top_m: float
    upper_arm_m: float
    forearm_m: float
    hand_m: float
    thigh_m: float
    shin_m: float
    foot_m: float
    shoulder_width_m: float
    hip_width_m: float

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or value <= 0:
                raise BodyError(f"{_segment(item.name)} must be a positive length in metres, "
                                f"not {value!r}")
        stature = self.stature_m
        if not MIN_STATURE_M <= stature <= MAX_STATURE_M:
            raise BodyError(f"these segments make a body {stature:.2f} m tall; a player is "
                            f"{MIN_STATURE_M:g} to {MAX_STATURE_M:g} m")
        low, high = PROPORTION_LIMITS
        for item in fields(self):
            expected = RATIOS[item.name] * stature
            value = getattr(self, item.name)
            if not low * expected <= value <= high * expected:
                raise BodyError(f"{_segment(item.name)} of {value * 100:.1f} cm is out of all "
                                f"proportion for a body {stature:.2f} m tall (a person's is "
                                f"about {expected * 100:.0f} cm); check the calibration")

    @property
    def stature_m(self) -> float:
        """Standing height: ankle-high feet, legs, trunk, neck and head to the crown."""
        ankle_m = 0.5 * self.foot_m  # the ankle stands above the ball of the foot
        return (ankle_m + self.shin_m + self.thigh_m + self.spine_m + self.neck_m
                + self.head_m + self.head_top_m)

    @classmethod
    def from_stature(cls, stature_m: float) -> Body:
        """The average body of that height."""
        if not isinstance(stature_m, (int, float)) or not math.isfinite(stature_m) \
                or not MIN_STATURE_M <= stature_m <= MAX_STATURE_M:
            raise BodyError(f"a height of {stature_m!r} m is not a player's; give "
                            f"{MIN_STATURE_M:g} to {MAX_STATURE_M:g} m")
        return cls(**{name: ratio * stature_m for name, ratio in RATIOS.items()})

    def skeleton(self) -> Skeleton:
        """The game skeleton with this body's lengths."""
        lengths = {"chest": self.spine_m, "neck": self.neck_m, "head": self.head_m,
                   "head_end": self.head_top_m}
        for side in ("left", "right"):
            lengths |= {f"{side}_shoulder": self.shoulder_width_m / 2,
                        f"{side}_elbow": self.upper_arm_m, f"{side}_hand": self.forearm_m,
                        f"{side}_hand_end": self.hand_m, f"{side}_hip": self.hip_width_m / 2,
                        f"{side}_knee": self.thigh_m, f"{side}_foot": self.shin_m,
                        f"{side}_foot_end": self.foot_m}
        return game_skeleton(lengths)


def skeleton_stature_m(skeleton: Skeleton) -> float:
    """The standing height of a game skeleton, measured as :attr:`Body.stature_m` is."""
    lengths = dict(zip(skeleton.names, skeleton.bone_lengths_m))
    return float(0.5 * lengths["left_foot_end"] + lengths["left_foot"] + lengths["left_knee"]
                 + lengths["chest"] + lengths["neck"] + lengths["head"] + lengths["head_end"])


def _segment(field_name: str) -> str:
    return field_name.removesuffix("_m").replace("_", " ")

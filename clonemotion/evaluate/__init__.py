"""Judging a performance (Baek et al. 2003, section 5): key postures, flashes, score and advice.

Conventions of this package (on top of those of :mod:`clonemotion.kinematics`):

- **What is compared** is what the five markers measure: the joints they stand for
  (:mod:`clonemotion.kinematics.markers`), ``(frames, 5, 3)`` in metres, with a visibility mask
  ``(frames, 5)``. The reference gives the same five points from the retargeted motion, so the
  player is compared with the dance as their own body should do it.
- **Body frame**: positions relative to a horizontal origin that follows the body
  (:func:`clonemotion.evaluate.bodyframe.body_origins_m`), heights above the floor unchanged, the
  axes those of the world (the player faces the screen, -Z). A player standing a step off the
  spot, or travelling with the dance, is judged on the posture, not on where they stand.
- **Normalised** lengths are fractions of the body's stature, so a tier or a score means the
  same for a child and an adult.
- **Times** are music time in seconds (``t_s``): a reference frame ``k`` is at
  ``offset_s + k / fps``, as the song's ``offset_s`` says.
"""

from clonemotion.evaluate.chart import Chart, KeyPosture, build_chart
from clonemotion.evaluate.judge import Flash, MomentJudge, Tier, judge_take
from clonemotion.evaluate.score import (
    Advice,
    EvaluationSettings,
    LimbScore,
    Result,
    evaluate_performance,
)

__all__ = [
    "Advice",
    "Chart",
    "EvaluationSettings",
    "Flash",
    "KeyPosture",
    "LimbScore",
    "MomentJudge",
    "Result",
    "Tier",
    "build_chart",
    "evaluate_performance",
    "judge_take",
]

"""The tracker as the cabinet's buttons, for the menus (song select, results, the practice
offer): a player who stands in the tracked area need not reach for a button.

- A hand held above the head for ``hold_s`` (1 s) is SELECT. Lower it (no hand above the
  head) before the next one: holding it up is one SELECT, however long.
- A sideways step of one foot, more than ``step_m`` (0.25 m) from where it stood and back
  within ``back_s`` (1 s), is LEFT or RIGHT: the player's left is -X (the player faces -Z).
  The action comes when the foot is back. A foot that stays out is the player moving to a new
  place; where it stands still for ``rest_s`` is its new rest.
- After any action, none for ``cooldown_s``: two feet stepping apart at once, or a step while a
  hand is up, are one action, not two.

Positions are MarkerFrame's (metres, world frame, Y up); times are the frames' ``t_s``. A
marker the tracker does not see changes nothing; one unseen for longer than ``lost_s`` drops
what it was doing (a hold starts again, a foot finds its rest again). The screens that watch
the player (calibration, play) take no gestures: the host feeds these only to the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from clonemotion.game.machine import Action
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking.frame import MarkerFrame

HEAD = MARKERS.index("head")
HANDS = [MARKERS.index("left_hand"), MARKERS.index("right_hand")]
FEET = [MARKERS.index("left_foot"), MARKERS.index("right_foot")]
X, Y = 0, 1


@dataclass
class _Foot:
    rest_x: float | None = None
    settle_t_s: float = 0.0
    settle_x: float = float("nan")
    out_t_s: float | None = None
    out_side: int = 0
    seen_t_s: float = float("-inf")


@dataclass
class Gestures:
    """Feed every tracker frame to :meth:`update`; it answers with the actions they make."""

    hold_s: float = 1.0
    above_m: float = 0.10  # the wrist this far above the head marker (the base of the skull)
    step_m: float = 0.25
    back_m: float = 0.10  # the foot within this of its rest is back
    back_s: float = 1.0
    rest_s: float = 0.3
    still_m: float = 0.05  # a foot within this of one place for rest_s is at rest there
    cooldown_s: float = 0.5
    lost_s: float = 0.5
    _up_since_s: float | None = None
    _held_fired: bool = False
    _hands_seen_s: float = float("-inf")
    _feet: list[_Foot] = field(default_factory=lambda: [_Foot(), _Foot()])
    _last_action_s: float = float("-inf")

    def update(self, frame: MarkerFrame) -> list[Action]:
        t = frame.t_s
        wanted = [a for a in (self._hand(frame), *self._steps(frame)) if a is not None]
        if not wanted or t - self._last_action_s < self.cooldown_s:
            return []
        self._last_action_s = t
        return wanted[:1]

    def hold_progress(self, t_s: float) -> float:
        """How far a hand held up is towards SELECT (0 to 1), for the screen to show."""
        if self._up_since_s is None or self._held_fired:
            return 0.0
        return float(np.clip((t_s - self._up_since_s) / self.hold_s, 0.0, 1.0))

    def _hand(self, frame: MarkerFrame) -> Action | None:
        t, seen, y = frame.t_s, frame.visible, frame.positions_m[:, Y]
        hands_seen = seen[HANDS]
        up = bool(seen[HEAD] and np.any(hands_seen & (y[HANDS] - y[HEAD] > self.above_m)))
        if not up and not (seen[HEAD] and hands_seen.all()):  # a hand unseen is not down
            if t - self._hands_seen_s > self.lost_s:
                self._up_since_s = None
            return None
        self._hands_seen_s = t
        if not up:
            self._up_since_s, self._held_fired = None, False
            return None
        if self._up_since_s is None:
            self._up_since_s = t
        if not self._held_fired and t - self._up_since_s >= self.hold_s:
            self._held_fired = True
            return Action.SELECT
        return None

    def _steps(self, frame: MarkerFrame) -> list[Action | None]:
        return [self._step(foot, frame, index) for foot, index in zip(self._feet, FEET)]

    def _step(self, foot: _Foot, frame: MarkerFrame, index: int) -> Action | None:
        t = frame.t_s
        if not frame.visible[index]:
            if t - foot.seen_t_s > self.lost_s:
                foot.rest_x, foot.out_t_s, foot.settle_x = None, None, float("nan")
            return None
        foot.seen_t_s = t
        x = float(frame.positions_m[index, X])
        if foot.rest_x is None:
            if not abs(x - foot.settle_x) <= self.still_m:  # NaN too: the first sight
                foot.settle_t_s, foot.settle_x = t, x
            elif t - foot.settle_t_s >= self.rest_s:
                foot.rest_x = foot.settle_x
            return None
        away = x - foot.rest_x
        if foot.out_t_s is None:
            if abs(away) > self.step_m:
                foot.out_t_s, foot.out_side = t, int(np.sign(away))
            return None
        if t - foot.out_t_s > self.back_s:  # it stayed out: the player moved
            foot.rest_x, foot.out_t_s = None, None
            foot.settle_t_s, foot.settle_x = t, x
            return None
        if abs(away) < self.back_m:
            foot.out_t_s = None
            return Action.LEFT if foot.out_side < 0 else Action.RIGHT
        return None

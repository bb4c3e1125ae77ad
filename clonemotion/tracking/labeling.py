"""Labeling: which of a passive tracker's unlabelled points is which of the five markers.

Each marker is a track: a constant-velocity Kalman filter per track (the three axes independent
and alike, so each track carries one 2 × 2 covariance of position and velocity). Every sample:

1. **Predict** each track to the sample's time. The process noise of a track adapts to how the
   marker moves: a surprise (a large innovation) raises it at once, calm lowers it quickly, so
   a racket hand in its swing gets a wide gate and a standing foot a tight one.
2. **Assign** points to tracks with :func:`scipy.optimize.linear_sum_assignment` on the
   negative log-likelihood of each point under each track's predicted Gaussian. A point outside
   a track's gate (Mahalanobis distance, chi-square) can never go to it; a track may also take
   no point, at the price of a ghost being that likely there (ghost density and detection
   probability), so ghosts far out in a gate and a marker hidden behind the body stay apart.
3. **Update** the tracks that took a point; tracks that did not coast on their prediction.
   A point taken after a miss, or far out in the gate, is doubtful: the track keeps, for one
   sample, the state it would have had with the next best point (or none), and returns to it
   when the next sample says the point was a ghost (both samples scored together: a small
   multi-hypothesis step).
   A marker coasting for at most ``max_predict_s`` is reported at its predicted position with
   ``estimated`` set (live gap filling), slowing down after its first missed sample as a limb
   does at the end of a move; beyond that it is *lost*: reported invisible, and it no longer
   gates points.
   Two hands (two feet) that meet are one blur to the filters: once they part, side by side,
   the body's sides say which is which (a clap, hands at the face, feet brought together go
   back to their own sides). Two feet hidden together while close count as met.
4. **Re-acquire** lost markers, and markers coasting now, from *candidates*: unassigned points
   that persisted for ``confirm_frames`` samples, each close to the last (ghosts come and go,
   markers stay); a coasting marker only from a candidate within reach of where it was last
   seen. A candidate must fit the body: the head well above the feet and over them, the feet
   near the floor and under the head, the hands within reach of the head, and left and right
   on their side of the body's lateral axis (kept from the seed pose and the tracked markers).
   After every marker was lost, each is looked for where it was on the body, not in the room:
   where it was last seen, moved as far as the head and feet (found again, or the two lowest
   candidates) moved.

Limits: two markers that meet (the wrists in a clap) are one point for a moment; which leaves
to which side is then a guess from their velocities, and a wrong guess swaps them until one is
lost. A ghost inside a hidden marker's gate is taken when it is likelier the marker than a
ghost (``ghost_density_per_m3``, ``detection_probability``); that is most of the errors left.

Seeding: the calibration pose ``(5, 3)`` (metres, world frame, ``MARKERS`` order), or, without
one, the body standing as for calibration (the feet the two lowest points, the head the highest
over them, a hand each side below it, left at -X: the player faces -Z), held still for
``confirm_frames`` samples so that ghost points among them cannot make the seed.

Shapes: a cloud's points ``(n, 3)``; an assignment ``(5,)`` of point indices, -1 for none. A
track holds its position and velocity (3 floats each) and one covariance per axis
``(var p, cov p v, var v)``. The live path handles one sample of five tracks at a time, so the
tracks are plain floats: numpy's cost per call would outweigh the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import gammaincinv

from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import PointCloud, StatusEvent

HEAD, LEFT_HAND, RIGHT_HAND, LEFT_FOOT, RIGHT_FOOT = range(len(MARKERS))
_NO_POINT = 1e9  # cost of a forbidden pairing (linear_sum_assignment takes no infinities)
_BODY_CHECK_EVERY = 10  # samples between checks of the body's axis and the hands' sides
_BREAK_REACH_M = 0.3  # after a break in the stream, how far from where it was a marker may be
_PAIRS = ((LEFT_HAND, RIGHT_HAND), (LEFT_FOOT, RIGHT_FOOT))
_FLOOR_REACH_M = 0.4  # a point lower than this may be a foot on the floor


@dataclass(frozen=True)
class LabelingOptions:
    """How the labeler trusts what it sees. Distances in metres, times in seconds."""

    noise_m: float = 0.003  # the tracker's measurement noise (standard deviation per axis)
    gate_probability: float = 0.9999  # share of true points a track's gate lets in
    # Acceleration noise intensity, m²/s³: the floor a calm marker falls back to, and how fast
    # it falls back (fraction kept per sample).
    min_process_noise: float = 20.0
    max_process_noise: float = 2500.0  # a racket hand's swing: 14 cm off a straight line
    process_noise_decay: float = 0.6
    # How many stray points (reflections, ghosts) a cubic metre holds per sample, and how often
    # the tracker sees a marker: together they price leaving a track without a point.
    ghost_density_per_m3: float = 1.0
    detection_probability: float = 0.9
    doubt_d2: float = 9.0  # a point this far out (squared sigmas) may be a ghost
    backup_margin: float = 2.0  # how much better (-2 log density) the state without it must be
    max_predict_s: float = 0.1  # longest occlusion filled by prediction (marked estimated)
    coast_slowing_s: float = 0.05  # time constant of a hidden marker's slowing down
    confirm_frames: int = 3  # samples a new point must persist before it may become a marker
    candidate_gate_m: float = 0.3  # how far a candidate point may move between samples
    max_speed_m_s: float = 15.0  # fastest a marker moves (a racket hand: 13.5 m/s)
    seed_speed_m_s: float = 3.0  # how fast a marker may be moving when the labels are seeded
    # Hands on each other's side of the body for this long more than on their own sides (time
    # with them near each other does not count) are taken as swapped labels (the real dances
    # cross arms for at most 0.85 s at a time): a swap after a clap or a fast cross is undone.
    swap_after_s: float = 2.5
    swap_margin_m: float = 0.15  # how far past each other the hands count as crossed
    # Two hands (two feet) this close are one blur to the filter: which is which when they part
    # is then decided by the body's sides once they are ``part_m`` apart (a clap, the hands
    # touching at the face, the feet brought together: they go back to their own sides).
    touch_m: float = 0.05
    part_m: float = 0.08
    # Two feet hidden at once this close count as met: one foot hid the other from a camera,
    # and the filter's guesses of where they went cross (the hands, hidden together, may be
    # crossed on the chest: for them this is no sign).
    hidden_feet_touch_m: float = 0.12
    # After every marker was lost, how long the first ones found again wait for the rest, so
    # that the body is found as a whole.
    dark_wait_s: float = 0.2

    @classmethod
    def from_config(cls, config) -> LabelingOptions:
        """The options the ``[labeling]`` settings give (:mod:`clonemotion.config`)."""
        return cls(noise_m=config["labeling.noise_mm"] / 1000.0,
                   max_predict_s=config["labeling.max_predict_s"],
                   confirm_frames=config["labeling.confirm_frames"])


class _Track:
    """One marker's constant-velocity Kalman filter, the axes alike: position and velocity
    (3 floats each), the covariance of each axis ``(var p, cov p v, var v)``, the acceleration
    noise intensity ``q`` (m²/s³) and the time since it last took a point. Plain floats: with
    five tracks a sample, numpy's cost per call would outweigh the arithmetic."""

    __slots__ = ("position", "velocity", "p00", "p01", "p11", "q", "missed_s")

    def __init__(self, position: list[float], velocity: list[float], p00: float, p01: float,
                 p11: float, q: float, missed_s: float = 0.0) -> None:
        self.position, self.velocity = position, velocity
        self.p00, self.p01, self.p11, self.q, self.missed_s = p00, p01, p11, q, missed_s

    def copy(self) -> _Track:
        return _Track(list(self.position), list(self.velocity), self.p00, self.p01, self.p11,
                      self.q, self.missed_s)

    def predict(self, dt: float) -> None:
        p, v = self.position, self.velocity
        p[0] += dt * v[0]
        p[1] += dt * v[1]
        p[2] += dt * v[2]
        q = self.q
        self.p00 += 2 * dt * self.p01 + dt * dt * self.p11 + q * dt ** 3 / 3
        self.p01 += dt * self.p11 + q * dt * dt / 2
        self.p11 += q * dt

    def update(self, point: list[float], variance: float) -> None:
        """Kalman update with a measured point."""
        p, v = self.position, self.velocity
        dx, dy, dz = point[0] - p[0], point[1] - p[1], point[2] - p[2]
        gain_p, gain_v = self.p00 / variance, self.p01 / variance
        p[0] += gain_p * dx
        p[1] += gain_p * dy
        p[2] += gain_p * dz
        v[0] += gain_v * dx
        v[1] += gain_v * dy
        v[2] += gain_v * dz
        self.p11 -= gain_v * self.p01
        self.p00 *= 1.0 - gain_p
        self.p01 *= 1.0 - gain_p
        self.missed_s = 0.0

    def costs(self, points: list[list[float]], r: float, gate: float) -> tuple[list[float], float]:
        """-2 log density of each point under the prediction (_NO_POINT outside the gate),
        and the innovation variance."""
        variance = self.p00 + r
        log_det = 3.0 * math.log(2 * math.pi * variance)
        x, y, z = self.position
        limit = gate * variance
        row = []
        for px, py, pz in points:
            squared = (px - x) ** 2 + (py - y) ** 2 + (pz - z) ** 2
            row.append(squared / variance + log_det if squared < limit else _NO_POINT)
        return row, variance


class Labeler:
    """Labels point clouds as the five markers, one sample at a time (see the module docstring).

    ``rate_hz`` is the tracker's sample rate (used where a sample's time step is unknown);
    ``seed`` the calibration pose ``(5, 3)``, or None to seed from the first sample that fits
    the body. After each :meth:`label`, ``assignment`` holds the cloud's point index each
    marker got (-1: none; a marker filled by prediction has none).
    """

    def __init__(self, rate_hz: float, seed: np.ndarray | None = None,
                 options: LabelingOptions | None = None) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.options = options or LabelingOptions()
        o = self.options
        self._gate = 2.0 * float(gammaincinv(1.5, o.gate_probability))  # chi-square, 3 dof
        self._r = o.noise_m ** 2
        # -2 log of the density at which a point is as likely a ghost as this marker
        clutter = o.ghost_density_per_m3 * (1 - o.detection_probability) / o.detection_probability
        self._miss_cost = -2.0 * math.log(max(clutter, 1e-12))
        count = len(MARKERS)
        self._miss_rows = [[self._miss_cost if i == j else _NO_POINT for j in range(count)]
                           for i in range(count)]
        self._tracks = [_Track([0.0] * 3, [0.0] * 3, self._r, 0.0, 1.0, o.min_process_noise)
                        for _ in range(count)]
        # one-sample backups: (the track without its doubtful point, what that point cost,
        # what the alternative cost)
        self._backups: dict[int, tuple[_Track, float, float]] = {}
        self._tracked = [False] * count  # not lost
        self._last_seen = [[0.0] * 3 for _ in range(count)]  # where its last point was
        self._last_t: float | None = None
        self._dt = 1.0 / self.rate_hz
        self._candidates: list[_Candidate] = []
        self._lateral = np.array([1.0, 0.0, 0.0])  # the player's right, horizontal
        self._recent: list[np.ndarray] = []  # the last clouds, while waiting for a seed
        self._samples = 0
        self._crossed_s = 0.0  # how much longer the hands were on the wrong sides than not
        self._touched = [False] * len(_PAIRS)  # the pair met and has not parted since
        # where the markers were last seen before every one was lost, until all are back
        self._before_dark: list[list[float]] | None = None
        self._dark_wait_s = 0.0  # how long the markers found after the dark waited for the rest
        self.assignment = np.full(count, -1)
        if seed is not None:
            self.reset(seed)

    @property
    def seeded(self) -> bool:
        return any(self._tracked) or self._last_t is not None

    def reset(self, seed: np.ndarray) -> None:
        """Start again from a known pose ``(5, 3)`` (a calibration); NaN rows start lost."""
        seed = np.asarray(seed, dtype=float).reshape(len(MARKERS), 3)
        known = np.isfinite(seed).all(axis=1)
        o = self.options
        for i, track in enumerate(self._tracks):
            # velocity unknown: a few m/s, moving as a limb in a dance may
            track.__init__(seed[i].tolist() if known[i] else [0.0] * 3, [0.0] * 3, self._r,
                           0.0, o.seed_speed_m_s ** 2, o.min_process_noise)
            self._last_seen[i] = list(track.position)
        self._tracked = known.tolist()
        self._backups = {}
        self._candidates = []
        self._touched = [False] * len(_PAIRS)
        self._before_dark, self._dark_wait_s = None, 0.0
        # the body's right from the feet (the hands of a seed may be crossed, or wrong)
        feet_only = known & np.array([False, False, False, True, True])
        lateral = _lateral_from(seed, feet_only)
        self._lateral = lateral if lateral is not None else np.array([1.0, 0.0, 0.0])

    # -- one sample ------------------------------------------------------------------------

    def label(self, cloud: PointCloud) -> MarkerFrame:
        """The five markers in this cloud; samples must come in time order."""
        positions, visible, estimated = self._step(cloud)
        return MarkerFrame(cloud.t_s, positions, visible, source_t_s=cloud.source_t_s,
                           sequence=cloud.sequence, estimated=estimated)

    def _step(self, cloud: PointCloud) -> tuple[list, list[bool], list[bool]]:
        array = np.asarray(cloud.points_m, dtype=float).reshape(-1, 3)
        if not np.isfinite(array).all():
            array = array[np.isfinite(array).all(axis=1)]
        points = array.tolist()
        count = len(MARKERS)
        nan = [math.nan] * 3
        if self._last_t is None and not any(self._tracked):
            self.assignment = np.full(count, -1)
            if not self._seed_from(array):
                return [nan] * count, [False] * count, [False] * count
            self._last_t = cloud.t_s
            self.assignment = self._seed_order
            return array[self._seed_order], [True] * count, [False] * count
        dt = cloud.t_s - self._last_t if self._last_t is not None else 1.0 / self.rate_hz
        if not dt > 0:
            dt = 1.0 / self.rate_hz
        self._last_t = cloud.t_s
        self._dt = dt
        # A marker hidden for more than a sample slows down as a limb does at the end of a move
        # (a foot landing, a hand at the turn): running on at full speed, two hidden feet
        # coming together pass through each other and come back with their labels swapped.
        slowing = math.exp(-dt / self.options.coast_slowing_s)
        for track in self._tracks:
            if track.missed_s > 0:
                v = track.velocity
                v[0], v[1], v[2] = v[0] * slowing, v[1] * slowing, v[2] * slowing
            track.predict(dt)
        if dt > self.options.max_predict_s:
            # A break in the stream: the motion before it says nothing of where the markers
            # went since; look for each near where it was, as at a seed.
            for track in self._tracks:
                track.position = [a - dt * b for a, b in zip(track.position, track.velocity)]
                track.velocity = [0.0] * 3
                track.p00 = min(track.p00, _BREAK_REACH_M ** 2)
                track.p01 = 0.0
                track.p11 = min(track.p11, self.options.seed_speed_m_s ** 2)
            self._backups = {}
        for backup, _, _ in self._backups.values():
            backup.predict(dt)
        taken = self._assign(points)
        limit = self.options.max_predict_s + 1e-9
        for i, track in enumerate(self._tracks):
            if taken[i] < 0:
                track.missed_s += dt
                if track.missed_s > limit:
                    self._tracked[i] = False
        if self._before_dark is None and not any(self._tracked):
            self._before_dark = [list(p) for p in self._last_seen]
        if self._candidates or -1 in taken:
            self._reacquire(points, taken)
        if self._before_dark is not None and all(self._tracked):
            self._before_dark = None
        self._part_by_sides(taken)
        self._samples += 1
        if self._samples % _BODY_CHECK_EVERY == 0:
            self._check_sides(dt * _BODY_CHECK_EVERY, taken)
        self.assignment = np.array(taken)
        visible = [t >= 0 or tracked for t, tracked in zip(taken, self._tracked)]
        # a labelled marker is where its point was; a coasting one where it is predicted
        positions = [points[t] if t >= 0 else track.position if shown else nan
                     for track, t, shown in zip(self._tracks, taken, visible)]
        estimated = [shown and t < 0 for t, shown in zip(taken, visible)]
        return positions, visible, estimated

    def _assign(self, points: list[list[float]]) -> list[int]:
        """Points to tracks, and the Kalman update of the tracks that took one."""
        count = len(MARKERS)
        taken = [-1] * count
        if not points or not any(self._tracked):
            self._backups = {}
            return taken
        rows, variances = [], []
        for i, track in enumerate(self._tracks):
            if self._tracked[i]:
                row, variance = track.costs(points, self._r, self._gate)
            else:
                row, variance = [_NO_POINT] * len(points), 0.0
            rows.append(row + self._miss_rows[i])
            variances.append(variance)
        _, columns = linear_sum_assignment(np.array(rows))
        n = len(points)
        costs = [self._miss_cost] * count
        for i, j in enumerate(columns.tolist()):
            if j < n and self._tracked[i]:
                taken[i] = j
                costs[i] = rows[i][j]
        if self._backups:
            self._resolve_backups(points, taken, costs, variances)
        o = self.options
        dt3 = self._dt ** 3
        for i, j in enumerate(taken):
            if j < 0:
                continue
            track = self._tracks[i]
            point = points[j]
            x, y, z = track.position
            squared = (point[0] - x) ** 2 + (point[1] - y) ** 2 + (point[2] - z) ** 2
            # A point after a miss, or far out in the gate, may be a ghost: keep the track
            # without it for one sample (see _resolve_backups).
            if track.missed_s > 0 or squared > o.doubt_d2 * variances[i]:
                self._backups[i] = self._alternative(i, rows[i][:n], taken, points,
                                                     variances[i], costs[i])
            track.update(point, variances[i])
            # The intensity that would have made this innovation a one-sigma one: taken at
            # once when larger, decaying otherwise.
            track.q = min(max(track.q * o.process_noise_decay, squared / dt3,
                              o.min_process_noise), o.max_process_noise)
            self._last_seen[i] = list(points[j])
        return taken

    def _alternative(self, i: int, row: list[float], taken: list[int],
                     points: list[list[float]], variance: float, cost: float
                     ) -> tuple[_Track, float, float]:
        """Track ``i`` without its doubtful point: updated with the next best free point in
        its gate, or coasting when there is none; with the two choices' costs."""
        alternative = self._tracks[i].copy()
        others = set(taken)
        best, best_cost = -1, self._miss_cost
        for j, value in enumerate(row):
            if value < best_cost and j not in others:
                best, best_cost = j, value
        if best >= 0:
            alternative.update(points[best], variance)
        else:
            alternative.missed_s += self._dt
        return alternative, cost, best_cost

    def _resolve_backups(self, points: list[list[float]], taken: list[int], costs: list[float],
                         variances: list[float]) -> None:
        """A track that took a doubtful point last sample kept the state it had without it.
        When that state explains this sample better (the point was a ghost and the marker is
        back where it was going), the track returns to it."""
        backups, self._backups = self._backups, {}
        for i, (backup, doubtful_cost, alternative_cost) in backups.items():
            if not self._tracked[i]:
                continue
            others = {j for k, j in enumerate(taken) if j >= 0 and k != i}
            choices = [j for j in range(len(points)) if j not in others]
            if not choices:
                continue
            row, variance = backup.costs([points[j] for j in choices], self._r, self._gate)
            best = min(range(len(row)), key=row.__getitem__)
            # Two samples scored together: the doubtful point then this sample's choice,
            # against the alternative then the backup's best point.
            if (alternative_cost + row[best] + self.options.backup_margin
                    < doubtful_cost + costs[i]):
                self._tracks[i] = backup
                taken[i] = choices[best]
                costs[i] = row[best]
                variances[i] = variance

    def _part_by_sides(self, taken: list[int]) -> None:
        """A pair of tracks that met (``touch_m``, or two feet hidden together) gets its labels
        from the body's sides when both take points ``part_m`` apart side by side again: the
        filter's guess of which went where is worthless after they were one blur."""
        o, tracks = self.options, self._tracks
        for k, (left, right) in enumerate(_PAIRS):
            if not (self._tracked[left] and self._tracked[right]):
                continue
            (lx, ly, lz), (rx, ry, rz) = tracks[left].position, tracks[right].position
            distance = math.dist((lx, ly, lz), (rx, ry, rz))
            hidden = taken[left] < 0 and taken[right] < 0
            if distance < o.touch_m or (
                    left == LEFT_FOOT and hidden and distance < o.hidden_feet_touch_m):
                self._touched[k] = True
            elif self._touched[k] and distance > o.part_m and taken[left] >= 0 \
                    and taken[right] >= 0:
                lateral = self._lateral
                side = (rx - lx) * lateral[0] + (ry - ly) * lateral[1] + (rz - lz) * lateral[2]
                if abs(side) > 0.5 * distance:  # side by side, not one above the other
                    self._touched[k] = False
                    if side < 0:
                        self._swap(left, right, taken)

    def _swap(self, left: int, right: int, taken: list[int]) -> None:
        """Exchange the labels of two tracks."""
        tracks, seen = self._tracks, self._last_seen
        tracks[left], tracks[right] = tracks[right], tracks[left]
        seen[left], seen[right] = seen[right], seen[left]
        taken[left], taken[right] = taken[right], taken[left]
        self._backups.pop(left, None)
        self._backups.pop(right, None)

    def _check_sides(self, since_s: float, taken: list[int]) -> None:
        """Follow the body's lateral axis on the feet as the player turns, and undo a swap of
        the hands that has lasted ``swap_after_s``."""
        tracks, tracked = self._tracks, self._tracked
        if tracked[LEFT_FOOT] and tracked[RIGHT_FOOT]:
            axis = np.subtract(tracks[RIGHT_FOOT].position, tracks[LEFT_FOOT].position)
            axis[1] = 0.0
            norm = float(np.linalg.norm(axis))
            # a turn moves the axis little between checks; a crossing step flips it
            if norm > 0.1 and float(np.dot(axis, self._lateral)) > 0.3 * norm:
                blended = 0.7 * self._lateral + 0.3 * axis / norm
                self._lateral = blended / np.linalg.norm(blended)
        if not (tracked[LEFT_HAND] and tracked[RIGHT_HAND]):
            self._crossed_s = 0.0
            return
        side = float(np.dot(np.subtract(tracks[RIGHT_HAND].position,
                                        tracks[LEFT_HAND].position), self._lateral))
        # time on the wrong sides counts up, time on the right sides down, time near each
        # other neither
        margin = self.options.swap_margin_m
        change = since_s if side < -margin else -since_s if side > margin else 0.0
        self._crossed_s = max(0.0, self._crossed_s + change)
        if self._crossed_s > self.options.swap_after_s:
            self._swap(LEFT_HAND, RIGHT_HAND, taken)
            self._crossed_s = 0.0

    # -- seeding and re-acquisition --------------------------------------------------------

    def _seed_from(self, points: np.ndarray) -> bool:
        """Seed from the body standing as for calibration among the points that held still
        (within 5 cm) over the last ``confirm_frames`` samples — ghosts come and go, so they
        cannot make the seed; False until then."""
        self._recent = [*self._recent, points][-self.options.confirm_frames:]
        still = np.ones(len(points), dtype=bool)
        for earlier in self._recent[:-1]:
            if len(earlier) == 0:
                return False
            nearest = np.linalg.norm(points[:, None, :] - earlier[None, :, :], axis=2).min(
                axis=1) if len(points) else np.zeros(0)
            still &= nearest < 0.05
        if len(self._recent) < self.options.confirm_frames:
            return False
        chosen = np.flatnonzero(still)
        order = _standing(points[chosen])
        if order is None:
            return False
        self._seed_order = chosen[order]
        self.reset(points[self._seed_order])
        return True

    def _reacquire(self, points: list[list[float]], taken: list[int]) -> None:
        """Follow unassigned points as candidates while a marker is missing; give confirmed
        ones to lost markers, or to markers coasting now when within reach of where they were
        last seen."""
        o = self.options
        targets = [i for i in range(len(MARKERS)) if not self._tracked[i] or taken[i] < 0]
        if not targets:
            self._candidates = []
            return
        dt = self._dt
        free = set(range(len(points))) - set(taken)
        kept: list[_Candidate] = []
        unclaimed = set(free)
        for candidate in sorted(self._candidates, key=lambda c: -c.hits):
            # A candidate may miss a sample (a marker coming back can be hidden again); each
            # point also starts a candidate of its own, so a ghost that took a marker's point
            # does not hide the marker.
            since = candidate.since_s + dt
            x, y, z = candidate.predicted(since)
            j = min(free, key=lambda j: (points[j][0] - x) ** 2 + (points[j][1] - y) ** 2
                    + (points[j][2] - z) ** 2) if free else -1
            limit = o.candidate_gate_m * since * self.rate_hz if candidate.hits < 2 else max(
                0.05, 0.5 * math.hypot(*candidate.velocity) * since)
            if j >= 0 and math.dist(points[j], (x, y, z)) < limit:
                free.discard(j)
                velocity = [(a - b) / since for a, b in zip(points[j], candidate.position)]
                if math.hypot(*velocity) <= o.max_speed_m_s:
                    kept.append(_Candidate(points[j], velocity, candidate.hits + 1, j))
            elif candidate.since_s == 0.0 and candidate.hits > 1:
                kept.append(_Candidate(candidate.position, candidate.velocity, candidate.hits,
                                       -1, since))
        kept.extend(_Candidate(points[j], [0.0] * 3, 1, j) for j in sorted(unclaimed))
        self._candidates = kept
        best: dict[int, _Candidate] = {}  # the longest-followed candidate on each point
        for c in kept:
            if c.hits >= o.confirm_frames and c.index >= 0 and (
                    c.index not in best or c.hits > best[c.index].hits):
                best[c.index] = c
        confirmed = list(best.values())
        if not confirmed:
            return
        if self._before_dark is not None and not any(self._tracked) \
                and len(confirmed) < len(MARKERS) and self._dark_wait_s < o.dark_wait_s:
            # After the dark, the whole body at once: one marker found alone is found by where
            # it was in the room, which says little after the player moved.
            self._dark_wait_s += dt
            return
        self._dark_wait_s = 0.0
        positions = np.array([track.position for track in self._tracks])
        seen = np.array([t >= 0 for t in taken]) & np.array(self._tracked)
        lateral = _lateral_from(positions, seen)
        if lateral is not None and float(np.dot(lateral, self._lateral)) > 0:
            self._lateral = lateral
        dark = self._before_dark
        moved = self._moved_in_the_dark(confirmed) if dark is not None else (0.0, 0.0)
        cost = np.full((len(targets), len(confirmed)), _NO_POINT)
        for a, marker in enumerate(targets):
            # from where it was last seen, as far as it can have gone since
            reach = (math.inf if not self._tracked[marker]
                     else o.max_speed_m_s * self._tracks[marker].missed_s + 0.1)
            last = self._last_seen[marker]
            if dark is not None and not self._tracked[marker]:
                last = [dark[marker][0] + moved[0], dark[marker][1], dark[marker][2] + moved[1]]
            for b, candidate in enumerate(confirmed):
                distance = math.dist(candidate.position, last)
                if distance < reach and self._fits(marker, np.array(candidate.position),
                                                   positions):
                    cost[a, b] = distance
        rows, columns = linear_sum_assignment(cost)
        for a, b in zip(rows, columns):
            if cost[a, b] >= _NO_POINT:
                continue
            marker, candidate = targets[a], confirmed[b]
            speed2 = sum(v * v for v in candidate.velocity)
            self._tracks[marker] = _Track(
                list(candidate.position), list(candidate.velocity), self._r, 0.0,
                2 * self._r / dt ** 2, min(max(speed2 / dt, o.min_process_noise),
                                           o.max_process_noise))
            self._last_seen[marker] = list(candidate.position)
            self._tracked[marker] = True
            self._backups.pop(marker, None)
            taken[marker] = candidate.index
            self._candidates = [c for c in self._candidates if c.index != candidate.index]

    def _moved_in_the_dark(self, confirmed: list[_Candidate]) -> tuple[float, float]:
        """How far (x, z) the player walked while every marker was lost: the head and feet
        found again since, against where they were before; before any of them is found, the
        two lowest candidates when they are near the floor (the feet, back) against where the
        feet were; else nothing. Markers lost in the dark are looked for where they were on
        the body, not in the room: a hand raised to where the head was is no head."""
        dark, tracks = self._before_dark, self._tracks
        anchors = [(tracks[m].position, dark[m]) for m in (HEAD, LEFT_FOOT, RIGHT_FOOT)
                   if self._tracked[m]]
        if not anchors:
            low = sorted(confirmed, key=lambda c: c.position[1])[:2]
            if len(low) < 2 or low[1].position[1] > _FLOOR_REACH_M:
                return 0.0, 0.0
            mid = [0.5 * (low[0].position[i] + low[1].position[i]) for i in range(3)]
            was = [0.5 * (dark[LEFT_FOOT][i] + dark[RIGHT_FOOT][i]) for i in range(3)]
            anchors = [(mid, was)]
        return (sum(now[0] - was[0] for now, was in anchors) / len(anchors),
                sum(now[2] - was[2] for now, was in anchors) / len(anchors))

    def _fits(self, marker: int, point: np.ndarray, position: np.ndarray) -> bool:
        """Body priors for a re-acquired marker, against the markers still tracked."""
        tracked = self._tracked
        height = point[1]
        lateral = self._lateral
        if marker == HEAD:
            feet = [m for m in (LEFT_FOOT, RIGHT_FOOT) if tracked[m]]
            if any(height < position[m, 1] + 0.8 for m in feet):
                return False
            return not feet or all(_horizontal(point - position[m]) < 0.8 for m in feet)
        if marker in (LEFT_FOOT, RIGHT_FOOT):
            if height > 0.6:
                return False
            if tracked[HEAD] and (position[HEAD, 1] - height < 0.8
                                  or _horizontal(position[HEAD] - point) > 1.0):
                return False
            twin = RIGHT_FOOT if marker == LEFT_FOOT else LEFT_FOOT
            if tracked[twin]:
                side = float(np.dot(point - position[twin], lateral))
                return side < 0.05 if marker == LEFT_FOOT else side > -0.05
            return True
        if tracked[HEAD] and float(np.linalg.norm(point - position[HEAD])) > 1.3:
            return False
        twin = RIGHT_HAND if marker == LEFT_HAND else LEFT_HAND
        if tracked[HEAD] and not tracked[twin]:
            side = float(np.dot(point - position[HEAD], lateral))
            return side < 0.1 if marker == LEFT_HAND else side > -0.1
        return True


def _standing(points: np.ndarray) -> np.ndarray | None:
    """Indices of the five markers in points of a body standing for calibration (facing -Z,
    so left at -X): the feet the two lowest near the floor, the head the highest point over
    them, a hand each side of the head below it; None when the points do not show one."""
    if len(points) < len(MARKERS):
        return None
    by_height = np.argsort(points[:, 1])
    feet = by_height[:2]
    if points[feet, 1].max() > 0.6:
        return None
    middle = points[feet].mean(axis=0)
    over = [j for j in by_height[2:][::-1]
            if math.hypot(*(points[j] - middle)[[0, 2]]) < 0.8]
    if not over or points[over[0], 1] < points[feet, 1].max() + 0.8:
        return None
    head = over[0]
    x = points[head, 0]
    arms = [j for j in by_height[2:] if j != head
            and points[feet, 1].max() + 0.3 < points[j, 1] < points[head, 1] + 0.1
            and math.hypot(*(points[j] - points[head])[[0, 2]]) < 1.0]
    left = [j for j in arms if points[j, 0] < x - 0.05]
    right = [j for j in arms if points[j, 0] > x + 0.05]
    if not left or not right:
        return None
    near = lambda j: float(np.linalg.norm(points[j] - points[head]))  # noqa: E731
    left_foot, right_foot = feet[np.argsort(points[feet, 0])]
    return np.array([head, min(left, key=near), min(right, key=near), left_foot, right_foot])


def _lateral_from(positions: np.ndarray, known: np.ndarray) -> np.ndarray | None:
    """The body's right, horizontal: from the left to the right hand and foot."""
    axis = np.zeros(3)
    for left, right in ((LEFT_HAND, RIGHT_HAND), (LEFT_FOOT, RIGHT_FOOT)):
        if known[left] and known[right]:
            axis += positions[right] - positions[left]
    axis[1] = 0.0
    norm = float(np.linalg.norm(axis))
    return axis / norm if norm > 0.1 else None


@dataclass
class _Candidate:
    """An unassigned point followed over samples: maybe a marker coming back, maybe a ghost."""

    position: list[float]
    velocity: list[float]
    hits: int
    index: int  # the point's index in the current cloud, -1 when it missed this sample
    since_s: float = 0.0  # time from its last point to this sample

    def predicted(self, dt: float) -> tuple[float, float, float]:
        return tuple(p + v * dt for p, v in zip(self.position, self.velocity))  # type: ignore


def _horizontal(vector: np.ndarray) -> float:
    return math.hypot(float(vector[0]), float(vector[2]))


class LabeledSource:
    """A :class:`~clonemotion.tracking.source.MarkerSource` over a source of point clouds.

    Status events pass through unchanged; samples that already are :class:`MarkerFrame`
    objects (a source that knows its markers) pass through too.
    """

    def __init__(self, source, labeler: Labeler) -> None:
        self.source = source
        self.labeler = labeler
        self.name = f"{getattr(source, 'name', 'source')} (labelled)"

    def open(self) -> None:
        self.source.open()

    def poll(self) -> list[MarkerFrame | StatusEvent]:
        return list(self._labelled(self.source.poll()))

    def _labelled(self, items) -> Iterator[MarkerFrame | StatusEvent]:
        for item in items:
            if isinstance(item, PointCloud):
                yield self.labeler.label(item)
            else:
                yield item

    def close(self) -> None:
        self.source.close()

    @property
    def finished(self) -> bool:
        return bool(getattr(self.source, "finished", False))


def labeling_accuracy(assignments: np.ndarray, truth: list[np.ndarray] | tuple[np.ndarray, ...]
                      ) -> tuple[float, int, int]:
    """Score labelled samples against the truth of :func:`clonemotion.tracking.synthetic.scramble`.

    ``assignments`` ``(F, 5)`` holds the point index each marker got (-1 for none). Counted
    over every (sample, visible true marker): right when the marker got exactly its own point;
    a wrong point or no point is wrong. A point given to a marker the tracker did not see (a
    ghost, or another marker's point) is wrong too and is added to the count. Returns
    ``(accuracy, right, counted)``.
    """
    right = counted = 0
    for k, labels in enumerate(truth):
        got = assignments[k]
        for marker in range(len(MARKERS)):
            present = np.flatnonzero(labels == marker)
            if len(present):
                counted += 1
                right += int(got[marker] == present[0])
            elif got[marker] >= 0:
                counted += 1
    return (right / counted if counted else 1.0), right, counted


"""Bright-blob detection: where the IR or retroreflective markers are in one camera image.

A marker lit through an IR filter is a small, round, bright spot on a dark image. The detector
thresholds the image once (``cv2.threshold`` to zero below ``threshold``, so the pixels kept
still carry their brightness), finds the outer contours of the bright regions, and for each
takes the intensity-weighted moments of its bounding box (``cv2.moments`` on the thresholded
grey pixels): the centroid is subpixel, and the second moments give the blob's roundness.
Regions whose area is far from the expected marker size (a single hot pixel, a lamp, two
markers merged into one) or that are not round enough are dropped.

Why not ``cv2.SimpleBlobDetector``: it runs several thresholds, and its defaults look for dark
blobs (``blobColor=0``) with ``minArea=25`` (NOTES.md, Trackers); one threshold plus contours
is several times faster and its weighted centroid is more exact.

Conventions: images ``(height, width)`` uint8 (a colour image is taken as grey); pixels
``(u, v)`` with the origin at the top left of the image and the centre of the first pixel at
``(0, 0)``, ``u`` to the right, ``v`` down (OpenCV's). Shapes: centroids ``(n, 2)`` pixels,
areas and roundness ``(n,)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class BlobSettings:
    """What a marker looks like in the image.

    ``threshold`` (0-255): the grey level a marker's pixels reach and the background does not.
    ``diameter_px``: the expected diameter of a marker's bright region; a region's area must lie
    between ``min_area_ratio`` and ``max_area_ratio`` times the area of that disc (and be at
    least ``min_area_px``). ``min_roundness``: the least ratio of the blob's minor to its major
    axis (1 is a disc, two touching discs give about 0.5).
    """

    threshold: int = 128
    diameter_px: float = 6.0
    min_area_ratio: float = 0.1
    max_area_ratio: float = 6.0
    min_area_px: int = 2
    min_roundness: float = 0.6

    def __post_init__(self) -> None:
        if not 0 <= self.threshold <= 254:
            raise ValueError(f"threshold must be a grey level from 0 to 254, got {self.threshold}")
        if not (math.isfinite(self.diameter_px) and self.diameter_px > 0):
            raise ValueError(f"diameter_px must be positive, got {self.diameter_px}")
        if not 0 <= self.min_roundness <= 1:
            raise ValueError(f"min_roundness is a ratio from 0 to 1, got {self.min_roundness}")

    @property
    def area_range_px(self) -> tuple[float, float]:
        """The smallest and largest area (pixels) a marker's region may have."""
        disc = math.pi * self.diameter_px ** 2 / 4
        return max(float(self.min_area_px), self.min_area_ratio * disc), self.max_area_ratio * disc


@dataclass(frozen=True)
class Blobs:
    """The markers found in one image: ``centroids_px`` ``(n, 2)``, ``areas_px`` ``(n,)`` (pixels
    over the threshold), ``roundness`` ``(n,)`` (minor / major axis), and how many regions the
    filters dropped (``rejected``)."""

    centroids_px: np.ndarray
    areas_px: np.ndarray
    roundness: np.ndarray
    rejected: int = 0

    def __len__(self) -> int:
        return len(self.centroids_px)


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        if image.shape[2] == 1:
            return image[:, :, 0]
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"an image is (height, width) or (height, width, channels), got "
                         f"{image.shape}")
    return image


def detect_blobs(image: np.ndarray, settings: BlobSettings | None = None) -> Blobs:
    """The bright, round, marker-sized blobs of ``image`` (see the module docstring)."""
    settings = settings or BlobSettings()
    grey = _grey(np.asarray(image))
    if grey.dtype != np.uint8:
        grey = np.clip(grey, 0, 255).astype(np.uint8)
    # Zero below the threshold; what is kept keeps its brightness and weights the centroid.
    # Subtracting the threshold makes the weights fall to zero at the blob's edge, so the few
    # pixels that only just cross it (noise decides which) barely move the centroid.
    _, kept = cv2.threshold(grey, settings.threshold, 255, cv2.THRESH_TOZERO)
    contours, _ = cv2.findContours(kept, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    low, high = settings.area_range_px
    centroids, areas, roundness = [], [], []
    rejected = 0
    threshold = settings.threshold
    for contour in contours:
        x, y, w, h = cv2.boundingRect(contour)
        if w * h < low:
            rejected += 1
            continue
        box = kept[y:y + h, x:x + w]
        weights = cv2.subtract(box, threshold)  # saturating: pixels at zero stay zero
        area = cv2.countNonZero(box)
        m = cv2.moments(weights)
        m00 = m["m00"]
        if not (low <= area <= high) or m00 <= 0:
            rejected += 1
            continue
        mu20, mu02, mu11 = m["mu20"] / m00, m["mu02"] / m00, m["mu11"] / m00
        spread = math.hypot(mu20 - mu02, 2 * mu11)
        major, minor = mu20 + mu02 + spread, mu20 + mu02 - spread
        ratio = math.sqrt(max(minor, 0.0) / major) if major > 0 else 1.0
        if ratio < settings.min_roundness:
            rejected += 1
            continue
        centroids.append((x + m["m10"] / m00, y + m["m01"] / m00))
        areas.append(area)
        roundness.append(ratio)
    return Blobs(np.array(centroids, dtype=float).reshape(-1, 2),
                 np.array(areas, dtype=float), np.array(roundness, dtype=float), rejected)

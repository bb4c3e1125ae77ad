"""Bright-blob detection: subpixel centroids of rendered markers, and the filters that keep
hot pixels, lamps and merged markers out."""

import numpy as np
import pytest

from clonemotion.tracking.blobs import BlobSettings, detect_blobs
from tests.camera_scenes import draw_blobs


def _nearest_error(truth: np.ndarray, found: np.ndarray) -> np.ndarray:
    return np.linalg.norm(truth[:, None] - found[None], axis=2).min(axis=1)


def test_centroids_of_blurred_noisy_blobs_are_subpixel():
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(20):
        # five blobs spread over a 640x480 image, apart from each other and the edges
        columns = rng.permutation(np.linspace(40, 600, 5)) + rng.uniform(-20, 20, 5)
        pixels = np.column_stack([columns, rng.uniform(40, 440, 5)])
        image = draw_blobs(pixels, rng.uniform(1.2, 3.0, 5), rng=rng)
        blobs = detect_blobs(image)
        assert len(blobs) == 5
        errors.append(_nearest_error(pixels, blobs.centroids_px))
    errors = np.concatenate(errors)
    assert errors.mean() < 0.05
    assert errors.max() < 0.15


def test_colour_images_are_taken_as_grey():
    pixels = np.array([[100.3, 200.7], [400.5, 100.2]])
    grey = draw_blobs(pixels, 2.0)
    colour = np.repeat(grey[:, :, None], 3, axis=2)
    np.testing.assert_allclose(detect_blobs(colour).centroids_px,
                               detect_blobs(grey).centroids_px, atol=1e-3)


def test_a_dark_image_has_no_blobs():
    image = draw_blobs(np.empty((0, 2)), 2.0, noise=5.0)
    assert len(detect_blobs(image)) == 0
    assert detect_blobs(image).centroids_px.shape == (0, 2)


def test_hot_pixels_and_large_lamps_are_rejected_by_area():
    image = draw_blobs(np.array([[320.0, 240.0]]), 2.0)
    image[50, 50] = 255  # a hot pixel
    image[300:360, 500:560] = 240  # a lamp: far larger than a marker
    blobs = detect_blobs(image, BlobSettings(diameter_px=6.0))
    assert len(blobs) == 1
    assert blobs.rejected == 2
    np.testing.assert_allclose(blobs.centroids_px[0], [320.0, 240.0], atol=0.1)


def test_two_merged_markers_are_rejected_by_roundness():
    # two spots 5 px apart merge into one elongated region: its centroid is no marker's
    image = draw_blobs(np.array([[300.0, 200.0], [305.0, 200.0], [100.0, 100.0]]), 1.8)
    blobs = detect_blobs(image)
    assert len(blobs) == 1
    np.testing.assert_allclose(blobs.centroids_px[0], [100.0, 100.0], atol=0.1)
    assert blobs.roundness[0] > 0.8
    lenient = detect_blobs(image, BlobSettings(min_roundness=0.0))
    assert len(lenient) == 2


def test_threshold_setting_decides_what_is_bright():
    image = draw_blobs(np.array([[200.0, 200.0]]), 2.0, peak=110.0)  # a dim marker
    assert len(detect_blobs(image, BlobSettings(threshold=128))) == 0
    assert len(detect_blobs(image, BlobSettings(threshold=60))) == 1


@pytest.mark.parametrize("field, value", [("threshold", 255), ("diameter_px", 0.0),
                                          ("min_roundness", 1.5)])
def test_impossible_settings_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        BlobSettings(**{field: value})

"""ChArUco calibration of the tracking cameras: the board, its pictures, intrinsics, poses, floor.

The board: a chessboard of ``squares`` (columns x rows) whose white squares hold ArUco markers
of :data:`DICTIONARY`; what is found and measured are its inner chessboard corners
(``(columns - 1) * (rows - 1)`` of them, ids row by row). Its default, 7 x 5 squares of 110 mm
with 85 mm markers, is 770 x 550 mm: it fits A1 paper (glue it to foam board: it must be flat),
and a 640 x 480 camera (50-60 degrees wide) reads it flat on the floor up to about 3 m away
(measured on rendered views). Measure the printed squares and give the measured sizes
(``camera.board_square_m``, ``camera.board_marker_m``).

The board's own frame (OpenCV's): origin at the outer corner of the top-left square of the
printed picture, +x along its top edge to the right, +y down its left edge, +z into the board
(away from someone who reads it). Board points are ``(N, 3)`` metres with z = 0.

**Floor registration** — the world (the game's frame: Y up, floor Y = 0, the player faces -Z
toward the screen, right at +X) is defined by the board lying flat on the floor, printed side
up, its top edge toward the screen and its centre where the player stands (or at
``centre_m = (x, z)`` on the floor). So board +x is world +X, board +y is world +Z (toward the
player's back) and board +z is world -Y (into the floor): :data:`BOARD_TO_WORLD`.

**Extrinsics** — every camera sees the board on the floor at the same placement, so each
camera's pose in the board's frame (planar PnP over its pictures pooled, :func:`board_pose`) is
its pose in the world; no camera-to-camera step is needed. What limits it is where the corners
are found: at 2.5-3 m the floor board's squares are 15-25 px and squashed, and OpenCV's corners
there are off by 0.1-0.4 px (its window reaches into the markers; 15 mm mean camera position
error). So every corner is found again where the picture is point symmetric about it
(:func:`refine_by_symmetry`, the lens views' too): measured on rendered views of six cameras,
see ``benchmarks/camera_calibration.py``.

OpenCV ≥ 4.7 calibration path: :class:`cv2.aruco.CharucoDetector` ``detectBoard`` →
``board.matchImagePoints`` → :func:`refine_by_symmetry` → :func:`cv2.calibrateCamera`; the
poses by :func:`cv2.solvePnP`. Cameras are
:class:`~clonemotion.tracking.camera_model.CameraModel` (``x_cam = rotation @ x_world +
translation_m``). Pixels ``(N, 2)``, pixel centres at integer coordinates.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from clonemotion.errors import CalibrationError, TrackerError
from clonemotion.tracking.camera_model import CameraModel

DICTIONARY = cv2.aruco.DICT_4X4_50
DICTIONARY_NAME = "DICT_4X4_50"
SQUARES = (7, 5)  # columns, rows
SQUARE_M = 0.11
MARKER_M = 0.085

# Board axes in world axes (columns): board x -> world X, board y -> world Z, board z -> -Y.
BOARD_TO_WORLD = np.array([[1.0, 0.0, 0.0],
                           [0.0, 0.0, -1.0],
                           [0.0, 1.0, 0.0]])

MIN_CORNERS = 6  # fewer corners than this in a picture give no reliable pose
GRID = 3  # coverage is counted in GRID x GRID regions of the image


@dataclass(frozen=True)
class BoardSpec:
    """A printed ChArUco board: its squares and their measured sizes."""

    squares: tuple[int, int] = SQUARES
    square_m: float = SQUARE_M
    marker_m: float = MARKER_M

    def __post_init__(self) -> None:
        columns, rows = self.squares
        if columns < 3 or rows < 3:
            raise CalibrationError(f"a ChArUco board needs at least 3 x 3 squares, not "
                                   f"{columns} x {rows}")
        if not 0 < self.marker_m < self.square_m:
            raise CalibrationError(f"the board's markers ({self.marker_m * 1000:g} mm) must be "
                                   f"smaller than its squares ({self.square_m * 1000:g} mm)")

    @classmethod
    def from_config(cls, settings) -> BoardSpec:
        return cls(SQUARES, float(settings["camera.board_square_m"]),
                   float(settings["camera.board_marker_m"]))

    @property
    def size_m(self) -> tuple[float, float]:
        return self.squares[0] * self.square_m, self.squares[1] * self.square_m

    @property
    def centre_m(self) -> np.ndarray:
        """The board's centre in its own frame."""
        width_m, height_m = self.size_m
        return np.array([width_m / 2, height_m / 2, 0.0])

    def board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(DICTIONARY)
        return cv2.aruco.CharucoBoard(self.squares, self.square_m, self.marker_m, dictionary)

    def corners_m(self) -> np.ndarray:
        """``(K, 3)`` the inner chessboard corners, by id."""
        return np.asarray(self.board().getChessboardCorners(), dtype=float).reshape(-1, 3)


# --- Pictures of the board --------------------------------------------------------------------

def board_image(spec: BoardSpec, px_per_m: float, *, margin_m: float = 0.0) -> np.ndarray:
    """The board as a greyscale picture at exactly ``px_per_m`` (to print, and to render views).

    Drawn square by square with ``generateImageMarker`` rather than ``board.generateImage``,
    whose squares are rounded to whole pixels unevenly (0.4 % too small at 100 px a square):
    here every edge falls where the board's geometry puts it, to 1/px_per_m.
    """
    board = spec.board()
    columns, rows = spec.squares
    margin = int(round(margin_m * px_per_m))
    width = int(round(columns * spec.square_m * px_per_m))
    height = int(round(rows * spec.square_m * px_per_m))
    image = np.full((height + 2 * margin, width + 2 * margin), 255, np.uint8)

    def px(metres: float) -> int:
        return int(round(metres * px_per_m))

    marker_corners = [np.asarray(c, dtype=float).reshape(4, 3) for c in board.getObjPoints()]
    with_marker = {(int(c[0, 0] // spec.square_m), int(c[0, 1] // spec.square_m))
                   for c in marker_corners}
    for row in range(rows):
        for column in range(columns):
            if (column, row) not in with_marker:
                image[margin + px(row * spec.square_m):margin + px((row + 1) * spec.square_m),
                      margin + px(column * spec.square_m):
                      margin + px((column + 1) * spec.square_m)] = 0
    dictionary = board.getDictionary()
    side = px(spec.marker_m)
    for marker_id, corners in zip(board.getIds().ravel(), marker_corners):
        drawn = cv2.aruco.generateImageMarker(dictionary, int(marker_id), side, borderBits=1)
        top, left = margin + px(corners[0, 1]), margin + px(corners[0, 0])
        image[top:top + side, left:left + side] = drawn
    return image


def render_view(spec: BoardSpec, camera: CameraModel, board_rotation: np.ndarray,
                board_translation_m: np.ndarray, *, rng: np.random.Generator | None = None,
                blur_px: float = 0.6, noise: float = 2.0, background: int = 110,
                supersample: int = 3) -> np.ndarray:
    """What ``camera`` sees of the board placed at ``x_world = board_rotation @ x_board +
    board_translation_m``: a greyscale ``(height, width)`` uint8 picture, lens distortion,
    blur (Gaussian, ``blur_px`` standard deviation) and sensor noise (``noise`` grey levels)
    included. The truth a calibration test compares with."""
    width, height = camera.image_size
    k = max(1, int(supersample))
    u = (np.arange(width * k) + 0.5) / k - 0.5
    v = (np.arange(height * k) + 0.5) / k - 0.5
    grid = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 1, 2)
    rays = cv2.undistortPoints(grid, camera.matrix, camera.distortion).reshape(-1, 2)
    rays = np.hstack([rays, np.ones((len(rays), 1))])
    # The board in the camera's frame: x_cam = r @ x_board + t.
    r = camera.rotation @ np.asarray(board_rotation, dtype=float)
    t = camera.rotation @ np.asarray(board_translation_m, dtype=float) + camera.translation_m
    normal = r[:, 2]
    along = rays @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (normal @ t) / along
    hit = rays * depth[:, None] - t
    on_board = hit @ r  # rows are r.T @ hit: board coordinates
    behind = ~(depth > 0)
    margin_m = spec.square_m / 2  # the paper's white border
    # Two texture pixels to a sample where the board is nearest: no aliasing, bounded memory.
    nearest_m = float(np.min(depth[~behind])) if (~behind).any() else 1.0
    px_per_m = float(np.clip(2.0 * k * camera.matrix[0, 0] / max(nearest_m, 1e-3), 1000.0,
                             8000.0))
    # A whole number of texture pixels to a square and to the border: every chessboard edge
    # then lies exactly where the geometry puts it (rounding each edge to a texture pixel
    # moved corners by up to 0.1 camera pixel on far boards).
    px_per_m = round(spec.square_m * px_per_m) / spec.square_m
    margin_px = round(margin_m * px_per_m)
    texture = board_image(spec, px_per_m, margin_m=margin_px / px_per_m)
    # Texture pixel centres at integers: board metre x sits at x * px_per_m + margin - 0.5.
    map_x = (on_board[:, 0] * px_per_m + margin_px - 0.5).astype(np.float32)
    map_y = (on_board[:, 1] * px_per_m + margin_px - 0.5).astype(np.float32)
    map_x[behind] = -10.0
    map_y[behind] = -10.0
    shape = (height * k, width * k)
    sampled = cv2.remap(texture, map_x.reshape(shape), map_y.reshape(shape), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    picture = cv2.resize(sampled.astype(np.float32), (width, height),
                         interpolation=cv2.INTER_AREA)
    # Paper is not pure white nor ink pure black under a camera.
    picture = 30.0 + picture * (200.0 / 255.0)
    if blur_px > 0:
        picture = cv2.GaussianBlur(picture, (0, 0), blur_px)
    if noise > 0:
        rng = np.random.default_rng(0) if rng is None else rng
        picture = picture + rng.normal(0.0, noise, picture.shape)
    return np.clip(np.rint(picture), 0, 255).astype(np.uint8)


# --- Finding the board -----------------------------------------------------------------------

@dataclass(frozen=True)
class BoardView:
    """The board's corners found in one picture: ``ids (N,)``, ``board_m (N, 3)`` where they
    are on the board, ``pixels (N, 2)`` where they are in the picture."""

    ids: np.ndarray
    board_m: np.ndarray
    pixels: np.ndarray

    @property
    def count(self) -> int:
        return len(self.ids)


class BoardDetector:
    """Finds the board in greyscale (or colour) pictures; one detector for many pictures."""

    def __init__(self, spec: BoardSpec) -> None:
        self.spec = spec
        self.board = spec.board()
        parameters = cv2.aruco.DetectorParameters()
        parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.CharucoDetector(self.board, cv2.aruco.CharucoParameters(),
                                                   parameters)

    def detect(self, image: np.ndarray, *, refine: bool = True) -> BoardView | None:
        """The corners seen (at least :data:`MIN_CORNERS`), or None where the board is not
        found. ``refine``: each corner found again by the board's point symmetry about it
        (:func:`refine_by_symmetry`); without it, OpenCV's corners as they are."""
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _, _ = self._detector.detectBoard(image)
        if ids is None or len(ids) < MIN_CORNERS:
            return None
        board_m, pixels = self.board.matchImagePoints(corners, ids)
        view = BoardView(ids=np.asarray(ids, dtype=int).ravel(),
                         board_m=np.asarray(board_m, dtype=float).reshape(-1, 3),
                         pixels=np.asarray(pixels, dtype=float).reshape(-1, 2))
        if refine:
            view = refine_by_symmetry(image, view, self.spec)
        return view if view.count >= MIN_CORNERS else None


# The corner search (refine_by_symmetry): samples of its window, Gauss-Newton steps.
SYMMETRY_SAMPLES = 11  # sample pairs along the window's radius
SYMMETRY_STEPS = 12
SYMMETRY_MAX_STEP_PX = 0.5
SYMMETRY_MAX_SHIFT_PX = 1.5  # a corner the search moves further from OpenCV's is dropped
SYMMETRY_MAX_RESIDUAL = 0.3  # of the quarter-turn difference: more, and it is no corner


def symmetric_radius_m(spec: BoardSpec) -> float:
    """How far around an inner corner the printed board is point symmetric: the white margin
    of the two marker squares plus their markers' black border (one of the 4 + 2 cells of a
    DICT_4X4 marker); beyond it the markers' own bits differ."""
    return (spec.square_m - spec.marker_m) / 2 + spec.marker_m / 6


def refine_by_symmetry(picture: np.ndarray, view: BoardView, spec: BoardSpec) -> BoardView:
    """The corners found again where the picture is point symmetric about them.

    Around an inner corner the board is point symmetric (two dark squares, two white ones
    whose markers begin with the same black border, :func:`symmetric_radius_m`); a picture of
    it is too, through any symmetric blur, up to the perspective's change across the small
    window (a projective map is locally affine, and affine maps keep point symmetry). So the
    corner is the ``q`` minimising ``sum_d (I(q + d) - I(q - d))^2`` over the window (its
    shape and size on the board mapped into the picture by the board's homography, from the
    detected corners), solved by Gauss-Newton from OpenCV's corner.

    OpenCV's corners of a far, squashed board (squares of 15-25 px) are off by 0.1-0.4 px,
    its window reaching into the markers. Measured on rendered views of six cameras 2.5-3 m
    from the floor board (``benchmarks/camera_calibration.py``): corners 0.024 px RMS from the
    truth instead of 0.37 px; camera positions 1.1 mm off on average, 1.9 mm the worst,
    instead of 15 and 20 mm (lens and floor from the same pictures). A corner whose search
    fails (no contrast: hidden, or too small), is no corner (:data:`SYMMETRY_MAX_RESIDUAL`) or
    ends more than :data:`SYMMETRY_MAX_SHIFT_PX` away is dropped; one whose window would leave
    the picture keeps OpenCV's place.
    """
    count = view.count
    if count < 4:
        return view
    homography, _ = cv2.findHomography(view.board_m[:, :2], view.pixels)
    if homography is None or not np.isfinite(homography).all():
        return view  # corners on one line: no window shape; keep OpenCV's
    # The window's image offsets at each corner: the homography's derivative there (N, 2, 2).
    plane = np.column_stack([view.board_m[:, :2], np.ones(count)]) @ homography.T
    scale = plane[:, 2:3, None]
    jacobian = (homography[None, :2, :2] * scale
                - plane[:, :2, None] * homography[None, 2:3, :2]) / scale ** 2
    radius = 0.9 * symmetric_radius_m(spec)  # a margin for the blur of the bits beyond
    steps = np.arange(-SYMMETRY_SAMPLES, SYMMETRY_SAMPLES + 1) * (radius / SYMMETRY_SAMPLES)
    dx, dy = (grid.ravel() for grid in np.meshgrid(steps, steps))
    half = (np.hypot(dx, dy) <= radius) & ((dy > 0) | ((dy == 0) & (dx > 0)))  # d, not -d
    offsets_m = np.column_stack([dx[half], dy[half]])
    offsets = np.einsum("nij,kj->nki", jacobian, offsets_m)  # (N, K, 2) pixels
    # Only the part of the picture the windows reach, as float, with its gradients.
    reach = np.abs(offsets).max(axis=1) + SYMMETRY_MAX_SHIFT_PX + 3
    low = np.floor(np.maximum((view.pixels - reach).min(axis=0), 0)).astype(int)
    high = np.ceil(np.minimum((view.pixels + reach).max(axis=0),
                              [picture.shape[1] - 1, picture.shape[0] - 1])).astype(int)
    crop = picture[low[1]:high[1] + 1, low[0]:high[0] + 1].astype(np.float32)
    gradient_x = cv2.Sobel(crop, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gradient_y = cv2.Sobel(crop, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    start = view.pixels - low
    found = start.copy()
    ok = np.ones(count, bool)
    # A window that would leave the picture sees no symmetry there: OpenCV's corner is kept.
    size = np.array([picture.shape[1] - 1, picture.shape[0] - 1])
    whole = ((view.pixels - reach >= 0) & (view.pixels + reach <= size)).all(axis=1)

    def sample(image: np.ndarray, where: np.ndarray) -> np.ndarray:
        return cv2.remap(image, where[..., 0], where[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    for _ in range(SYMMETRY_STEPS):
        ahead = (found[:, None, :] + offsets).astype(np.float32)
        behind = (found[:, None, :] - offsets).astype(np.float32)
        residual = (sample(crop, ahead) - sample(crop, behind)).astype(float)  # (N, K)
        slope = np.stack([sample(gradient_x, ahead) - sample(gradient_x, behind),
                          sample(gradient_y, ahead) - sample(gradient_y, behind)],
                         axis=-1).astype(float)  # (N, K, 2): d residual / d q
        normal = np.einsum("nki,nkj->nij", slope, slope)
        right = np.einsum("nki,nk->ni", slope, residual)
        determinant = np.linalg.det(normal)
        solvable = determinant > 1e-9 * np.einsum("nii->n", normal) ** 2
        ok &= solvable
        normal[~solvable] = np.eye(2)
        step = -np.linalg.solve(normal, right[..., None])[..., 0]
        step = np.clip(np.where((ok & whole)[:, None], step, 0.0), -SYMMETRY_MAX_STEP_PX,
                       SYMMETRY_MAX_STEP_PX)
        found += step
        if np.abs(step).max() < 1e-3:
            break
    ok &= np.linalg.norm(found - start, axis=1) <= SYMMETRY_MAX_SHIFT_PX
    ok &= np.isfinite(found).all(axis=1)
    # A corner, not a blank or hidden patch: turned a quarter on the board, the window sees
    # dark where it saw light, so that difference is far larger than the symmetric one.
    turned = np.einsum("nij,kj->nki", jacobian, offsets_m[:, ::-1] * [-1.0, 1.0])
    centre = found[:, None, :].astype(np.float32)
    ahead = (found[:, None, :] + offsets).astype(np.float32)
    symmetric = sample(crop, ahead) - sample(crop, (centre - offsets).astype(np.float32))
    quarter = sample(crop, ahead) - sample(crop, (centre + turned).astype(np.float32))
    ok &= np.sqrt(np.mean(symmetric ** 2, axis=1)) < SYMMETRY_MAX_RESIDUAL * np.sqrt(
        np.mean(quarter ** 2, axis=1))
    ok |= ~whole
    return BoardView(view.ids[ok], view.board_m[ok], found[ok] + low)


def coverage(views: Iterable[BoardView], image_size: tuple[int, int]) -> np.ndarray:
    """``(GRID, GRID)`` bool, rows top to bottom: which regions of the image have seen board
    corners (a lens model is only as good as the parts of the image it was fitted on)."""
    width, height = image_size
    seen = np.zeros((GRID, GRID), bool)
    for view in views:
        column = np.clip((view.pixels[:, 0] * GRID / width).astype(int), 0, GRID - 1)
        row = np.clip((view.pixels[:, 1] * GRID / height).astype(int), 0, GRID - 1)
        seen[row, column] = True
    return seen


def coverage_text(seen: np.ndarray) -> str:
    """The coverage grid in one line, ``#`` seen and ``.`` not: ``[#.# / ### / ..#]``."""
    return "[" + " / ".join("".join("#" if cell else "." for cell in row) for row in seen) + "]"


# --- Intrinsics ------------------------------------------------------------------------------

MIN_VIEWS = 8


@dataclass(frozen=True)
class Intrinsics:
    """A camera's lens: ``matrix`` 3x3, ``distortion`` (k1, k2, p1, p2, k3), the RMS
    reprojection error in pixels of the fit, the views it used and their coverage."""

    image_size: tuple[int, int]
    matrix: np.ndarray
    distortion: np.ndarray
    rms_px: float
    views: int
    coverage: np.ndarray


def calibrate_intrinsics(views: Sequence[BoardView], image_size: tuple[int, int], *,
                         fix_k3: bool = True) -> Intrinsics:
    """Fit the lens to the board seen at many angles (:func:`cv2.calibrateCamera`).

    ``fix_k3`` keeps the sixth-order radial term at 0: ordinary webcam lenses do not need it
    and it makes the fit unstable when the corners of the image are thinly covered.
    Raises :class:`CalibrationError` with what to do when there are too few views.
    """
    views = [view for view in views if view.count >= MIN_CORNERS]
    if len(views) < MIN_VIEWS:
        raise CalibrationError(f"the board was found in {len(views)} pictures; a lens "
                               f"calibration needs at least {MIN_VIEWS}: show the board at "
                               "more angles and distances, filling the picture")
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    object_points = [view.board_m.astype(np.float32) for view in views]
    image_points = [view.pixels.astype(np.float32).reshape(-1, 1, 2) for view in views]
    try:
        rms, matrix, distortion, _, _ = cv2.calibrateCamera(
            object_points, image_points, tuple(int(s) for s in image_size), None, None,
            flags=flags)
    except cv2.error as error:
        raise CalibrationError(f"the lens fit failed ({error.err}): show the board at more "
                               "angles, tilted as well as straight on") from None
    matrix = np.asarray(matrix, dtype=float)
    distortion = np.asarray(distortion, dtype=float).ravel()[:5]
    if not (np.isfinite(matrix).all() and np.isfinite(distortion).all()):
        raise CalibrationError("the lens fit did not converge: show the board at more angles, "
                               "tilted as well as straight on")
    return Intrinsics(tuple(int(s) for s in image_size), matrix, distortion, float(rms),
                      len(views), coverage(views, image_size))


# --- Poses and the floor ---------------------------------------------------------------------

@dataclass(frozen=True)
class BoardPose:
    """The board in a camera's frame: ``x_cam = rotation @ x_board + translation_m``, with the
    RMS reprojection error of the corners it was found from."""

    rotation: np.ndarray
    translation_m: np.ndarray
    rms_px: float
    corners: int


def board_pose(views: Sequence[BoardView], matrix: np.ndarray,
               distortion: np.ndarray) -> BoardPose:
    """The pose of a board that stayed still while these pictures were taken (their corners
    pooled: more pictures average the noise away), by planar PnP refined by Levenberg-Marquardt.
    """
    views = [view for view in views if view.count >= MIN_CORNERS]
    if not views:
        raise CalibrationError("the board was not found: lay it where the camera sees it "
                               "whole, lit evenly, and try again")
    board_m = np.vstack([view.board_m for view in views])
    pixels = np.vstack([view.pixels for view in views])
    ok, rvec, tvec = cv2.solvePnP(board_m, pixels, matrix, distortion,
                                  flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise CalibrationError("the board's pose could not be found: lay it flat, seen whole")
    rvec, tvec = cv2.solvePnPRefineLM(board_m, pixels, matrix, distortion, rvec, tvec)
    if not (np.isfinite(rvec).all() and np.isfinite(tvec).all()):
        raise CalibrationError("the board's pose could not be found: lay it flat, seen whole "
                               "and nearer the camera")
    projected, _ = cv2.projectPoints(board_m, rvec, tvec, matrix, distortion)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - pixels) ** 2, axis=1))))
    rotation, _ = cv2.Rodrigues(rvec)
    return BoardPose(np.asarray(rotation, dtype=float), np.asarray(tvec, dtype=float).ravel(),
                     rms, len(pixels))


def floor_board_placement(spec: BoardSpec, centre_m: tuple[float, float] = (0.0, 0.0)
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Where the floor board is in the world, as ``(rotation, translation_m)`` with
    ``x_world = rotation @ x_board + translation_m``: flat on the floor (Y = 0), top edge toward
    the screen, its centre at world ``(centre_m[0], 0, centre_m[1])``."""
    centre_world = np.array([centre_m[0], 0.0, centre_m[1]])
    return BOARD_TO_WORLD.copy(), centre_world - BOARD_TO_WORLD @ spec.centre_m


def camera_on_floor(name: str, intrinsics: Intrinsics, pose: BoardPose, spec: BoardSpec,
                    centre_m: tuple[float, float] = (0.0, 0.0)) -> CameraModel:
    """The camera in the world from its view of the board lying on the floor (see the module
    docstring for how the board defines the world)."""
    board_rotation, board_translation_m = floor_board_placement(spec, centre_m)
    # x_cam = R_cb x_b + t_cb and x_b = R_wb^T (x_w - t_wb).
    rotation = pose.rotation @ board_rotation.T
    translation_m = pose.translation_m - rotation @ board_translation_m
    camera = CameraModel(name, intrinsics.image_size, intrinsics.matrix, intrinsics.distortion,
                         rotation, translation_m)
    if camera.centre_m[1] <= 0:
        raise CalibrationError(f"camera {name!r} comes out under the floor: the board was "
                               "seen from below (lay it printed side up) or is not flat")
    return camera


# --- Where the pictures come from ------------------------------------------------------------

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm")


def source_of(text: str) -> int | str:
    """A camera source as written by an operator: a number is a camera index, anything else a
    device path, a video file or a folder of pictures."""
    stripped = text.strip()
    return int(stripped) if stripped.isdigit() else stripped


def is_live(source: int | str) -> bool:
    """A camera (index or /dev device) rather than a recording (video file, picture folder)."""
    return isinstance(source, int) or str(source).startswith("/dev/")


def pictures(source: int | str, *, every: int = 1) -> Iterator[np.ndarray]:
    """Greyscale pictures from a camera (index or device path), a video file or a folder of
    pictures (in name order); ``every``: keep one picture in so many (videos repeat a view for
    many frames). Raises :class:`TrackerError` saying what to check when nothing can be read.
    """
    if isinstance(source, str) and Path(source).is_dir():
        files = sorted(p for p in Path(source).iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise TrackerError(f"{source}: no pictures ({', '.join(IMAGE_SUFFIXES)}) in this "
                               "folder")
        for index, path in enumerate(files):
            if index % every:
                continue
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise TrackerError(f"{path}: not a picture OpenCV can read")
            yield image
        return
    if isinstance(source, str) and not is_live(source) and not Path(source).is_file():
        raise TrackerError(f"{source}: no such camera, video file or folder of pictures")
    capture = cv2.VideoCapture(source)
    if not capture.isOpened():
        what = "camera" if is_live(source) else "video file"
        raise TrackerError(f"{source}: the {what} cannot be opened (check that it is "
                           "plugged in and no other program uses it; `clonemotion doctor` "
                           "lists the cameras)")
    try:
        index = 0
        while True:
            ok, frame = capture.read()
            if not ok:
                if is_live(source):
                    raise TrackerError(f"camera {source} stopped delivering pictures (check "
                                       "its cable)")
                return
            if index % every == 0:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
            index += 1
    finally:
        capture.release()


def sweep_poses(spec: BoardSpec, camera: CameraModel, count: int, rng: np.random.Generator,
                *, distance_m: tuple[float, float] = (1.1, 2.2), tilt_deg: float = 40.0
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` board placements ``(rotation, translation_m)`` in the world, facing
    ``camera`` at varied distances, tilts and parts of its picture: what an operator does with
    the board for a lens calibration, to render test pictures from."""
    from scipy.spatial.transform import Rotation

    width, height = camera.image_size
    placements = []
    while len(placements) < count:
        distance = rng.uniform(*distance_m)
        # Aim the board's centre at a random part of the picture (ideal pinhole ray).
        pixel = np.array([rng.uniform(0.2, 0.8) * width, rng.uniform(0.2, 0.8) * height, 1.0])
        ray = np.linalg.solve(camera.matrix, pixel)
        centre_cam = ray / np.linalg.norm(ray) * distance
        tilt = Rotation.from_euler("xyz", [rng.uniform(-tilt_deg, tilt_deg),
                                           rng.uniform(-tilt_deg, tilt_deg),
                                           rng.uniform(-20, 20)], degrees=True).as_matrix()
        rotation_cam = tilt  # board axes in camera axes: x right, y down, z away
        translation_cam = centre_cam - rotation_cam @ spec.centre_m
        # Back to the world: x_cam = R x_w + t.
        rotation = camera.rotation.T @ rotation_cam
        translation = camera.rotation.T @ (translation_cam - camera.translation_m)
        placements.append((rotation, translation))
    return placements


def camera_looking_at(name: str, image_size: tuple[int, int], matrix: np.ndarray,
                      distortion: np.ndarray, eye_m: Sequence[float],
                      target_m: Sequence[float]) -> CameraModel:
    """A camera at world point ``eye_m`` looking at ``target_m``, level (its picture's up is
    the world's up as far as the view allows): how test scenes place cameras."""
    eye = np.asarray(eye_m, dtype=float)
    forward = np.asarray(target_m, dtype=float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.vstack([right, down, forward])
    return CameraModel(name, image_size, matrix, distortion, rotation, -rotation @ eye)


# --- The operator's walk-through (`clonemotion calibrate cameras`) ----------------------------

@dataclass(frozen=True)
class CameraRequest:
    """A camera to calibrate: its name, where its lens pictures come from and where its
    pictures of the board on the floor come from (the same live camera, or a recording)."""

    name: str
    source: int | str
    floor_source: int | str


@dataclass(frozen=True)
class CalibrationPlan:
    """How a calibration is run and judged."""

    board: BoardSpec
    max_error_px: float = 0.5
    views: int = 20  # pictures a live camera collects for its lens
    every: int = 1  # of a video or live camera, look at one picture in so many
    min_move_px: float = 20.0  # a live view counts when the corners moved this much
    floor_pictures: int = 5
    patience: int = 150  # live pictures without the board before a hint (lens) or giving up
    board_at_m: tuple[float, float] = (0.0, 0.0)
    min_coverage: int = 5  # of the GRID x GRID regions


def _moved_px(view: BoardView, last: BoardView | None) -> float:
    if last is None:
        return float("inf")
    shared, here, there = np.intersect1d(view.ids, last.ids, return_indices=True)
    if len(shared) < MIN_CORNERS:
        return float("inf")
    return float(np.linalg.norm(view.pixels[here] - last.pixels[there], axis=1).mean())


def collect_lens_views(request: CameraRequest, plan: CalibrationPlan,
                       say=print) -> tuple[list[BoardView], tuple[int, int]]:
    """The board views of one camera for its lens, saying after each view how many there are
    and which regions of the picture they cover. A live camera is read until ``plan.views``
    views (each moved from the last); a recording is read to its end."""
    detector = BoardDetector(plan.board)
    live = is_live(request.source)
    views: list[BoardView] = []
    size: tuple[int, int] | None = None
    idle = 0
    for picture in pictures(request.source, every=plan.every):
        picture_size = (picture.shape[1], picture.shape[0])
        if size is None:
            size = picture_size
        elif picture_size != size:
            raise CalibrationError(f"camera {request.name!r}: its pictures change size "
                                   f"({size[0]} x {size[1]}, then {picture_size[0]} x "
                                   f"{picture_size[1]}): record them all alike")
        view = detector.detect(picture)
        if view is None or (live and _moved_px(view, views[-1] if views else None)
                            < plan.min_move_px):
            idle += 1
            if live and idle % plan.patience == 0:
                say(f"  {request.name}: no new view in {idle} pictures: "
                    + ("move the board to another angle or part of the picture" if view
                       else "the board is not seen; show it whole, in focus and lit"))
            continue
        idle = 0
        views.append(view)
        seen = coverage(views, size)
        target = f"/{plan.views}" if live else ""
        say(f"  {request.name}: view {len(views)}{target}, {view.count} corners, coverage "
            f"{coverage_text(seen)} {int(seen.sum())}/{GRID * GRID}")
        if live and len(views) >= plan.views:
            break
    if size is None:
        raise CalibrationError(f"camera {request.name!r}: {request.source} gave no pictures")
    return views, size


def calibrate_lens(request: CameraRequest, plan: CalibrationPlan, say=print) -> Intrinsics:
    """One camera's lens from the board at many angles, judged: too few views, too little of
    the picture covered or too large an error is a :class:`CalibrationError` saying what to do.
    """
    views, size = collect_lens_views(request, plan, say)
    try:
        lens = calibrate_intrinsics(views, size)
    except CalibrationError as error:
        raise CalibrationError(f"camera {request.name!r}: {error}") from None
    seen = int(lens.coverage.sum())
    say(f"{request.name}: lens from {lens.views} views: focal length {lens.matrix[0, 0]:.1f} x "
        f"{lens.matrix[1, 1]:.1f} px, centre ({lens.matrix[0, 2]:.1f}, "
        f"{lens.matrix[1, 2]:.1f}), coverage {coverage_text(lens.coverage)} {seen}/"
        f"{GRID * GRID}, reprojection error {lens.rms_px:.3f} px (limit "
        f"{plan.max_error_px:g})")
    if seen < plan.min_coverage:
        raise CalibrationError(f"camera {request.name!r}: the board was seen in only {seen} of "
                               f"the {GRID * GRID} regions of the picture "
                               f"{coverage_text(lens.coverage)}: show it near the edges and "
                               "corners too, then run again")
    if seen < GRID * GRID:
        say(f"  {request.name}: note: regions marked . never saw the board; the lens is "
            "least sure there (show the board there too for a better fit)")
    if lens.rms_px > plan.max_error_px:
        raise CalibrationError(
            f"camera {request.name!r}: the lens calibration's reprojection error "
            f"{lens.rms_px:.3f} px is above the limit {plan.max_error_px:g} px "
            "(camera.max_reprojection_px): keep the board flat (glued to stiff board), in "
            "focus, evenly lit and still in each picture, and run again")
    return lens


def place_on_floor(request: CameraRequest, lens: Intrinsics, plan: CalibrationPlan,
                   say=print) -> tuple[CameraModel, BoardPose]:
    """One camera's pose in the world from the board lying on the floor."""
    detector = BoardDetector(plan.board)
    views, missed = [], 0
    for picture in pictures(request.floor_source, every=plan.every):
        if (picture.shape[1], picture.shape[0]) != lens.image_size:
            raise CalibrationError(
                f"camera {request.name!r}: its floor pictures are {picture.shape[1]} x "
                f"{picture.shape[0]}, its lens pictures {lens.image_size[0]} x "
                f"{lens.image_size[1]}: use the same camera at the same resolution")
        view = detector.detect(picture)
        if view is not None:
            views.append(view)
            if len(views) >= plan.floor_pictures:
                break
        else:
            missed += 1
            if is_live(request.floor_source) and missed >= plan.patience:
                break  # a live camera never ends by itself
    if not views:
        raise CalibrationError(f"camera {request.name!r} does not see the board on the floor "
                               f"({request.floor_source}): lay it where the camera sees it "
                               "whole, nearer the camera (within about 3 m), and say "
                               "where with --board-at")
    pose = board_pose(views, lens.matrix, lens.distortion)
    try:
        camera = camera_on_floor(request.name, lens, pose, plan.board, plan.board_at_m)
    except CalibrationError as error:
        raise CalibrationError(f"{error}; run again") from None
    x, y, z = camera.centre_m
    board_centre = np.array([plan.board_at_m[0], 0.0, plan.board_at_m[1]])
    say(f"{request.name}: board on the floor in {len(views)} pictures, {pose.corners} "
        f"corners, reprojection error {pose.rms_px:.3f} px; camera at x {x:.3f}, y {y:.3f}, "
        f"z {z:.3f} m, {np.linalg.norm(camera.centre_m - board_centre):.2f} m from the board")
    if pose.rms_px > plan.max_error_px:
        raise CalibrationError(
            f"camera {request.name!r}: the board on the floor reprojects with "
            f"{pose.rms_px:.3f} px error, above the limit {plan.max_error_px:g} px: lay it "
            "flat, keep it still and in focus, and run again")
    return camera, pose

"""Pictures without a window: the same Renderer on a standalone (EGL) context drawing into a
framebuffer, read back as RGB arrays, and the writers that keep them — numbered PNG frames
(``clonemotion replay --frames DIR``) or a video (``--video FILE``, OpenCV's VideoWriter).

Arrays are ``(height, width, 3)`` uint8 RGB, top row first (OpenGL reads bottom row first;
OpenCV writes BGR: both are turned here, nowhere else).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType

import cv2
import moderngl
import numpy as np

from clonemotion.atomicfile import atomic_target, write_atomic
from clonemotion.errors import DisplayError, FileWriteError
from clonemotion.render.gl import framebuffer, release_framebuffer, standalone_context
from clonemotion.render.renderer import Overlay, Renderer
from clonemotion.render.view import FrameView

FOURCC_BY_SUFFIX = {".mp4": "mp4v", ".avi": "MJPG"}


def _no_overlays(ctx: moderngl.Context) -> list[Overlay]:
    return []


class Offscreen:
    """A Renderer of ``width`` x ``height`` pixels on its own context and framebuffer;
    ``overlays`` makes the overlays (the HUD) for that context."""

    def __init__(self, width: int, height: int,
                 overlays: Callable[[moderngl.Context], Iterable[Overlay]] = _no_overlays
                 ) -> None:
        if width < 1 or height < 1:
            raise DisplayError(f"offscreen pictures of {width}x{height} pixels: give a width "
                               "and height of at least 1")
        self.width, self.height = int(width), int(height)
        self.ctx = standalone_context()
        try:
            self.fbo = framebuffer(self.ctx, self.width, self.height)
            self.renderer = Renderer(self.ctx, self.width, self.height, overlays(self.ctx))
        except BaseException:
            self.ctx.release()
            raise
        self._pixels = bytearray(self.width * self.height * 3)

    def render(self, view: FrameView) -> np.ndarray:
        """The picture of ``view``: ``(height, width, 3)`` uint8 RGB, top row first."""
        with self.ctx:  # current even if another context was made since
            self.renderer.draw(view, self.fbo)
            self.fbo.read_into(self._pixels, components=3, alignment=1)
        rows = np.frombuffer(self._pixels, dtype=np.uint8).reshape(self.height, self.width, 3)
        return rows[::-1].copy()

    def close(self) -> None:
        """Free the renderer, the framebuffer and the context."""
        if self.ctx is None:
            return
        with self.ctx:
            self.renderer.release()
            release_framebuffer(self.fbo)
        self.ctx.release()
        self.ctx = None

    def __enter__(self) -> Offscreen:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()


def _check_picture(rgb: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
    picture = np.asarray(rgb)
    if picture.dtype != np.uint8 or picture.ndim != 3 or picture.shape[2] != 3:
        raise ValueError(f"a frame is (height, width, 3) uint8 RGB, not {picture.dtype} "
                         f"{picture.shape}")
    if size is not None and (picture.shape[1], picture.shape[0]) != size:
        raise ValueError(f"a frame of {picture.shape[1]}x{picture.shape[0]} for a video of "
                         f"{size[0]}x{size[1]}")
    return picture


def write_png(path: str | Path, rgb: np.ndarray) -> None:
    """A picture ``(h, w, 3)`` uint8 RGB as a PNG file, replaced whole (never torn)."""
    picture = _check_picture(rgb)
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(picture[..., ::-1]))
    if not ok:
        raise DisplayError(f"OpenCV could not encode the picture {path} as PNG")
    try:
        write_atomic(path, encoded.tobytes())
    except FileWriteError as error:
        raise DisplayError(str(error)) from None


class PngFrames:
    """Numbered PNG frames ``frame_000000.png``, ... in ``folder`` (made if missing), each
    written crash-safe: a cut-off run leaves whole frames only."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise DisplayError(f"cannot make the frames folder {self.folder}: "
                               f"{error.strerror}; name a folder you can write") from None
        if not self.folder.is_dir():
            raise DisplayError(f"the frames folder {self.folder} is not a folder; name a "
                               "folder (it is made if missing)")
        self.count = 0

    def path(self, index: int) -> Path:
        return self.folder / f"frame_{index:06d}.png"

    def write(self, rgb: np.ndarray) -> Path:
        """Write the next frame; returns its path."""
        target = self.path(self.count)
        write_png(target, rgb)
        self.count += 1
        return target

    def close(self) -> None:
        """Nothing stays open between frames; here for symmetry with :class:`VideoFile`."""

    def __enter__(self) -> PngFrames:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()


class VideoFile:
    """A video of ``size`` (width, height) at ``fps`` through OpenCV; the codec follows the
    suffix (:data:`FOURCC_BY_SUFFIX`: .mp4 mp4v, .avi MJPG)."""

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int]) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in FOURCC_BY_SUFFIX:
            raise DisplayError(f"cannot write the video {self.path}: name a file ending in "
                               f"{' or '.join(FOURCC_BY_SUFFIX)} (codecs "
                               f"{', '.join(FOURCC_BY_SUFFIX.values())})")
        if not self.path.parent.is_dir():
            raise DisplayError(f"cannot write the video {self.path}: the folder "
                               f"{self.path.parent} does not exist")
        if self.path.is_dir():
            raise DisplayError(f"cannot write the video {self.path}: it is a folder; name a "
                               "file")
        if not fps > 0:
            raise DisplayError(f"a video at {fps} frames a second: give a positive rate")
        self.size = (int(size[0]), int(size[1]))
        fourcc = FOURCC_BY_SUFFIX[suffix]
        # written beside the target and renamed over it when finished: a run cut off leaves
        # the old file (or none), never half a video
        self._target = ExitStack()
        try:
            temporary = self._target.enter_context(atomic_target(self.path, suffix))
        except FileWriteError as error:
            raise DisplayError(str(error)) from None
        self.writer = cv2.VideoWriter(str(temporary), cv2.VideoWriter_fourcc(*fourcc),
                                      float(fps), self.size)
        if not self.writer.isOpened():
            self.writer.release()
            self._target.__exit__(DisplayError, None, None)
            raise DisplayError(f"OpenCV cannot write the video {self.path} with the {fourcc} "
                               f"codec ({suffix}): check that the folder is writable, or use "
                               f"{' / '.join(f'{s} ({c})' for s, c in FOURCC_BY_SUFFIX.items())}")
        self.count = 0

    def write(self, rgb: np.ndarray) -> None:
        """Append a frame of the video's size."""
        if self.writer is None:
            raise DisplayError(f"the video {self.path} is closed")
        picture = _check_picture(rgb, self.size)
        self.writer.write(np.ascontiguousarray(picture[..., ::-1]))
        self.count += 1

    def close(self) -> None:
        """Finish the file (its index is written here) and put it in place."""
        self._finish(None)

    def _finish(self, error: BaseException | None) -> None:
        if self.writer is None:
            return
        self.writer.release()
        self.writer = None
        if error is None:
            try:
                self._target.close()
            except FileWriteError as failure:
                raise DisplayError(str(failure)) from None
        else:  # the film failed: the half-written video goes, the old file stays
            self._target.__exit__(type(error), error, error.__traceback__)

    def __enter__(self) -> VideoFile:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self._finish(error)

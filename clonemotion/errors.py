"""The project's own exception types.

Every error a person can cause (a bad file, a bad setting, a missing device) is raised as one of
these, with a message that says what is wrong, where, and what to do. Code that parses input
never lets ``IndexError``, ``KeyError`` or ``ValueError`` escape: it raises one of these instead.
"""

from __future__ import annotations

from pathlib import Path


class CloneMotionError(Exception):
    """Base of every error the game reports to a person."""


class FileFormatError(CloneMotionError):
    """A file could not be read: it names the file, the line (when known) and what was expected."""

    def __init__(self, path: str | Path | None, problem: str, *, line: int | None = None,
                 hint: str | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.problem = problem
        self.hint = hint
        where = self.path
        if line is not None:
            where = f"{where or 'line'}, line {line}" if where else f"line {line}"
        message = f"{where}: {problem}" if where else problem
        if hint:
            message = f"{message} ({hint})"
        super().__init__(message)


class BVHError(FileFormatError):
    """A BVH motion file is truncated, malformed or inconsistent."""


class SkeletonMappingError(CloneMotionError):
    """A motion's rig could not be mapped onto the game skeleton."""


class ConfigError(CloneMotionError):
    """A setting in config.toml (or given on the command line) is missing, unknown or invalid."""


class BodyError(CloneMotionError):
    """A body's measurements are impossible for a person (zero, negative, absurd proportions)."""


class MotionError(CloneMotionError):
    """A motion cannot be used as asked (for example resampled to an impossible rate)."""


class FileWriteError(CloneMotionError):
    """A file the game writes could not be written (missing folder, full disk, no permission)."""


class SongError(FileFormatError):
    """A song package (``song.toml`` and its files) or the song list is invalid."""


class SongWarning(UserWarning):
    """Something in a song package that is allowed but probably a mistake (an unknown key)."""


class TrackerError(CloneMotionError):
    """A marker source cannot be opened: no device, a refused port, a wrong setting."""


class MarkerFileError(FileFormatError):
    """A marker recording (C3D) or a marker map is unreadable or does not fit what is asked."""


class CalibrationError(CloneMotionError):
    """A calibration (body pose, cameras) cannot be made from what was measured; says what to do."""


class EvaluationError(CloneMotionError):
    """A performance cannot be judged as asked (no overlap with the song, wrong shapes)."""


class StoreError(CloneMotionError):
    """The cabinet's database (coins, credits, plays, high scores) cannot be used: names the
    file, what is wrong and what to do."""

    def __init__(self, path: str | Path | None, problem: str, *, hint: str | None = None) -> None:
        self.path = None if path is None else str(path)
        self.problem = problem
        self.hint = hint
        message = f"{self.path}: {problem}" if self.path else problem
        if hint:
            message = f"{message} ({hint})"
        super().__init__(message)


class DisplayError(CloneMotionError):
    """No picture can be made: no window, no OpenGL context, a shader that does not build."""


class AudioError(CloneMotionError):
    """A sound or the music cannot be played (no sound device, a file that does not decode)."""

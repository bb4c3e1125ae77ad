"""Settings: each declared once here with its type, default and help; read from ``config.toml``.

Where the file comes from, first found wins: the ``--config`` option, ``$CLONEMOTION_CONFIG``,
``config.toml`` in the current folder. Without any, the defaults below hold. Unknown sections
and keys are errors (a mistyped setting must not be silently ignored), and so are values of
the wrong type or out of range; each error names the file, the key and what is allowed.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from difflib import get_close_matches
from pathlib import Path
from typing import Any

from clonemotion.errors import ConfigError


@dataclass(frozen=True)
class Setting:
    section: str
    key: str
    kind: type
    default: Any
    help: str
    check: Callable[[Any], str | None] | None = None  # returns a complaint or None

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}"


def _one_of(*choices: str) -> Callable[[Any], str | None]:
    return lambda value: None if value in choices else f"must be one of {', '.join(choices)}"


def _between(low: float, high: float) -> Callable[[Any], str | None]:
    return lambda value: None if low <= value <= high else f"must be between {low} and {high}"


SETTINGS: tuple[Setting, ...] = (
    Setting("motion", "unit", str, "auto",
            "Length unit of BVH files: auto (guessed from the body's size), m, cm, mm, inch or "
            "cmu (CMU mocap units, 0.0254/0.45 m).",
            _one_of("auto", "m", "cm", "mm", "inch", "cmu")),
    Setting("motion", "game_fps", int, 60,
            "Frame rate, in frames per second, that motions on the game skeleton are "
            "resampled to.", _between(10, 240)),
    Setting("songs", "folder", str, "songs",
            "Folder that holds the song packages and songlist.toml; a relative path is taken "
            "from the folder of this settings file."),
    Setting("songs", "max_file_mb", int, 50,
            "Largest file, in MB, that `songs add` copies from removable media.",
            _between(1, 2000)),
)


class Config:
    """Effective settings: ``config["motion.unit"]``."""

    def __init__(self, values: Mapping[str, Any], source: str | None) -> None:
        self._values = dict(values)
        self.source = source

    def __getitem__(self, name: str) -> Any:
        return self._values[name]

    def items(self) -> list[tuple[str, Any]]:
        return sorted(self._values.items())

    def path(self, name: str) -> Path:
        """A path setting, relative paths taken from the settings file's folder (or the
        current folder when only defaults apply)."""
        value = Path(self[name]).expanduser()
        if value.is_absolute():
            return value
        return (Path(self.source).parent if self.source else Path.cwd()) / value


def defaults() -> Config:
    return Config({s.name: s.default for s in SETTINGS}, None)


def config_path(explicit: str | Path | None = None) -> Path | None:
    """The config file that applies, or None when only defaults apply."""
    if explicit is not None:
        return Path(explicit)
    from_env = os.environ.get("CLONEMOTION_CONFIG")
    if from_env:
        return Path(from_env)
    local = Path("config.toml")
    return local if local.is_file() else None


def load_config(explicit: str | Path | None = None) -> Config:
    """Read and check the settings file that applies (see the module docstring)."""
    path = config_path(explicit)
    if path is None:
        return defaults()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such settings file; check --config or "
                          "$CLONEMOTION_CONFIG") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot be read ({error})") from None
    return parse_config(text, str(path))


def parse_config(text: str, source: str = "<config>") -> Config:
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not valid TOML: {error}") from None
    declared = {s.name: s for s in SETTINGS}
    sections = {s.section for s in SETTINGS}
    values = {s.name: s.default for s in SETTINGS}
    for section, table in document.items():
        if section not in sections:
            raise ConfigError(f"{source}: unknown section [{section}]"
                              f"{_suggest(section, sections)}; sections are "
                              f"{', '.join(sorted(sections))}")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: '{section}' must be a [section] of settings")
        for key, value in table.items():
            name = f"{section}.{key}"
            setting = declared.get(name)
            if setting is None:
                known = [s.key for s in SETTINGS if s.section == section]
                raise ConfigError(f"{source}: unknown setting {name}{_suggest(key, known)}; "
                                  f"[{section}] has {', '.join(known)}")
            values[name] = _checked(setting, value, source)
    return Config(values, source)


def _checked(setting: Setting, value: Any, source: str) -> Any:
    wrong_type = (not isinstance(value, setting.kind)
                  or (setting.kind is int and isinstance(value, bool)))
    if setting.kind is float and isinstance(value, int) and not isinstance(value, bool):
        value, wrong_type = float(value), False
    if wrong_type:
        raise ConfigError(f"{source}: {setting.name} must be {setting.kind.__name__}, not "
                          f"{value!r} ({setting.help})")
    complaint = setting.check(value) if setting.check else None
    if complaint:
        raise ConfigError(f"{source}: {setting.name} = {value!r} {complaint}")
    return value


def _suggest(word: str, choices) -> str:
    close = get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""

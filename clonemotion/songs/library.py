"""The song list: which songs the cabinet offers, in what order, each enabled or not.

It is ``songlist.toml`` in the songs folder (setting ``songs.folder``), a file the operator may
also edit by hand::

    # Songs the cabinet offers, in this order.
    [[song]]
    id = "first-steps"
    enabled = true

Edits go through tomlkit so the operator's comments survive; every write is checked first and
then made atomic (temporary file, fsync, rename), so a crash leaves the old list or the new one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import tomlkit
import tomlkit.exceptions
from tomlkit.items import Whitespace

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import SongError
from clonemotion.songs.package import SONG_FILE, SONG_ID

SONG_LIST_FILE = "songlist.toml"
_HEADER = ("Songs the cabinet offers, in this order. Set enabled = false to keep a song but "
           "not offer it.\nEdit by hand or with `clonemotion songs …`; `clonemotion songs check` "
           "checks every song.")


@dataclass(frozen=True)
class Entry:
    id: str
    enabled: bool


class SongList:
    """The song list file, read and checked; edits are saved with :meth:`save`."""

    def __init__(self, folder: Path, document: tomlkit.TOMLDocument) -> None:
        self.folder = folder
        self.path = folder / SONG_LIST_FILE
        self._document = document
        self.entries = _entries(self.path, document)

    @classmethod
    def load(cls, folder: str | Path) -> SongList:
        """Read the list in ``folder``; a missing list is an empty one (not yet saved)."""
        folder = Path(folder)
        path = folder / SONG_LIST_FILE
        if not folder.is_dir():
            raise SongError(folder, "the songs folder does not exist",
                            hint="check --folder or the songs.folder setting")
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            document = tomlkit.document()
            document.add(tomlkit.comment(_HEADER.splitlines()[0]))
            for line in _HEADER.splitlines()[1:]:
                document.add(tomlkit.comment(line))
            return cls(folder, document)
        except (OSError, UnicodeDecodeError) as error:
            raise SongError(path, f"cannot be read ({error})") from None
        try:
            document = tomlkit.parse(text)
        except tomlkit.exceptions.ParseError as error:
            raise SongError(path, f"not valid TOML: {error}",
                            hint="fix the file by hand or restore it from a backup") from None
        return cls(folder, document)

    def ids(self, *, enabled_only: bool = False) -> list[str]:
        return [e.id for e in self.entries if e.enabled or not enabled_only]

    def position(self, song_id: str) -> int:
        for index, entry in enumerate(self.entries):
            if entry.id == song_id:
                return index
        raise SongError(self.path, f"song {song_id!r} is not in the list",
                        hint="`clonemotion songs list` shows the songs")

    def add(self, song_id: str, *, enabled: bool = True) -> None:
        if not SONG_ID.match(song_id):
            raise SongError(self.path, f"{song_id!r} is not a song id")
        if song_id in self.ids():
            raise SongError(self.path, f"song {song_id!r} is already in the list")
        table = tomlkit.table()
        table["id"] = song_id
        table["enabled"] = enabled
        self._songs().append(table)
        self._refresh()

    def remove(self, song_id: str) -> None:
        del self._songs()[self.position(song_id)]
        self._refresh()

    def set_enabled(self, song_id: str, enabled: bool) -> None:
        self._songs()[self.position(song_id)]["enabled"] = enabled
        self._refresh()

    def move(self, song_id: str, position: int) -> None:
        """Move a song to ``position`` (1 = first), the others keeping their order."""
        if not 1 <= position <= len(self.entries):
            raise SongError(self.path, f"position {position} is outside the list "
                            f"(1 to {len(self.entries)})")
        songs = self._songs()
        table = songs[self.position(song_id)]
        kept = [t for t in songs if t is not table]
        kept.insert(position - 1, table)
        fresh = tomlkit.aot()
        for item in kept:
            fresh.append(_tidy(item))
        self._document["song"] = fresh
        self._refresh()

    def text(self) -> str:
        return tomlkit.dumps(self._document)

    def save(self) -> None:
        """Check the list, then replace the file atomically."""
        text = self.text()
        _entries(self.path, tomlkit.parse(text))
        for entry in self.entries:
            if not (self.folder / entry.id / SONG_FILE).is_file():
                raise SongError(self.path, f"song {entry.id!r} has no folder with a "
                                f"{SONG_FILE} in {self.folder}")
        write_atomic(self.path, text)

    def _songs(self) -> tomlkit.items.AoT:
        if "song" not in self._document:
            self._document.append("song", tomlkit.aot())
        return self._document["song"]

    def _refresh(self) -> None:
        self.entries = _entries(self.path, self._document)


def _tidy(table: tomlkit.items.Table) -> tomlkit.items.Table:
    """The table without the blank lines after it: appended to an array of tables it gets one
    again, where keeping them would add a line at every move."""
    body = table.value.body
    while body and isinstance(body[-1][1], Whitespace):
        body.pop()
    return table


def _entries(path: Path, document: tomlkit.TOMLDocument) -> list[Entry]:
    unknown = [key for key in document if key != "song"]
    if unknown:
        raise SongError(path, f"unknown key {unknown[0]!r}; the list holds only [[song]] "
                        "tables")
    songs = document.get("song", [])
    if not isinstance(songs, list):
        raise SongError(path, "'song' must be a list of [[song]] tables")
    entries, seen = [], set()
    for number, table in enumerate(songs, start=1):
        if not isinstance(table, dict):
            raise SongError(path, f"song {number} must be a [[song]] table")
        extra = sorted(set(table) - {"id", "enabled"})
        if extra:
            raise SongError(path, f"song {number}: unknown key {extra[0]!r} (a [[song]] has "
                            "id and enabled)")
        song_id, enabled = table.get("id"), table.get("enabled", True)
        if not isinstance(song_id, str) or not SONG_ID.match(song_id):
            raise SongError(path, f"song {number}: id must be a song id such as "
                            f"\"first-steps\", not {song_id!r}")
        if not isinstance(enabled, bool):
            raise SongError(path, f"song {number} ({song_id}): enabled must be true or false")
        if song_id in seen:
            raise SongError(path, f"song {number}: {song_id!r} is listed twice")
        seen.add(song_id)
        entries.append(Entry(str(song_id), bool(enabled)))
    return entries

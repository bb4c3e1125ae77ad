"""Songs: the package format, the song list, the operator's song commands and the authoring of
the bundled songs (choreography and music made by code in the project)."""

from clonemotion.songs.library import SONG_LIST_FILE, SongList
from clonemotion.songs.package import SONG_FILE, Label, Song, load_song

__all__ = ["SONG_FILE", "SONG_LIST_FILE", "Label", "Song", "SongList", "load_song"]

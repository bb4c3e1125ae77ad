"""Real dances from the corpus turned into songs with `songs import-bvh` pass `songs check`."""

from __future__ import annotations

import pytest

from clonemotion.cli import main
from clonemotion.songs import SongList, load_song

DANCES = [("cmu_93_03.bvh", "Charleston"), ("cmu_143_34.bvh", "Chicken Dance"),
          ("cmu_143_35.bvh", "Macarena")]


@pytest.mark.parametrize("name, title", DANCES)
def test_imported_cmu_dances_pass_check(corpus, tmp_path, name, title, capsys):
    path = corpus / "bvh" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    library = tmp_path / "songs"
    library.mkdir()
    assert main(["songs", "--folder", str(library), "import-bvh", str(path), "--title", title,
                 "--drop-first-frame"]) == 0
    song_id = SongList.load(library).ids()[0]
    song = load_song(library / song_id)
    assert 60 <= song.bpm <= 200
    assert song.music_duration_s >= song.motion_duration_s
    assert "click track" in song.credits["music"]
    capsys.readouterr()
    assert main(["songs", "--folder", str(library), "check"]) == 0
    assert "1 songs ok, 0 with errors" in capsys.readouterr().out

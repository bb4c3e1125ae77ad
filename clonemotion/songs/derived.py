"""What the game derives from a song, computed once and kept in the song's cache."""

from __future__ import annotations

import numpy as np

from clonemotion.kinematics import GAME_JOINTS, Skeleton
from clonemotion.motion import Motion, map_to_game, read_bvh
from clonemotion.retarget.contacts import DEFAULT_THRESHOLD_M, Contact, detect_contacts
from clonemotion.songs.cache import load_or_build
from clonemotion.songs.package import SONG_FILE, Song

REFERENCE_VERSION = "1"  # raise it when reading or mapping a song's motion changes what it gives
CONTACTS_VERSION = f"1:{DEFAULT_THRESHOLD_M}:{REFERENCE_VERSION}"  # found on the reference


def reference_motion(song: Song) -> Motion:
    """The song's dance on the game skeleton, from the song's cache when its motion has not
    changed (parsing and mapping it is half of what each play costs to prepare)."""
    def build() -> dict[str, np.ndarray]:
        motion = read_bvh(song.motion_file, unit=song.motion_unit,
                          drop_first_frame=song.drop_first_frame).motion
        mapped = map_to_game(motion, song.rig).motion
        skeleton = mapped.skeleton
        return {"fps": np.float64(mapped.fps), "root_positions_m": mapped.root_positions_m,
                "local_quats": mapped.local_quats, "names": np.array(skeleton.names),
                "parents": skeleton.parents, "offsets_m": skeleton.offsets_m,
                "is_end": skeleton.is_end}

    data = load_or_build(song.folder, "reference", [song.motion_file, song.folder / SONG_FILE],
                         build, version=REFERENCE_VERSION)
    skeleton = Skeleton(tuple(str(name) for name in data["names"]), data["parents"],
                        data["offsets_m"], data["is_end"])
    return Motion(skeleton, float(data["fps"]), data["root_positions_m"], data["local_quats"])


def song_contacts(song: Song, reference: Motion) -> list[Contact]:
    """The reference's contacts, from the song's cache when its motion has not changed."""
    def build() -> dict[str, np.ndarray]:
        found = detect_contacts(reference)
        return {"kind": np.array([c.kind for c in found], dtype=np.int8),
                "part": np.array([GAME_JOINTS.index(c.part) for c in found], dtype=np.int16),
                "other": np.array([GAME_JOINTS.index(c.other) for c in found], dtype=np.int16),
                "frames": np.array([(c.start_frame, c.end_frame) for c in found],
                                   dtype=np.int64).reshape(-1, 2),
                "point_m": np.array([c.point_m for c in found]).reshape(-1, 3)}

    data = load_or_build(song.folder, "contacts", [song.motion_file, song.folder / SONG_FILE],
                         build, version=CONTACTS_VERSION)
    return [Contact(int(kind), GAME_JOINTS[part], GAME_JOINTS[other], int(start), int(end),
                    tuple(float(v) for v in point))
            for kind, part, other, (start, end), point in zip(
                data["kind"], data["part"], data["other"], data["frames"], data["point_m"])]

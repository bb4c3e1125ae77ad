"""A joint hierarchy with rest offsets (conventions: see :mod:`clonemotion.kinematics`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from clonemotion.errors import MotionError


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint names, parents and rest offsets; immutable so it can be shared between motions.

    ``is_end[j]`` marks end points (BVH "End Site"): joints that carry no rotation of their own
    and exist to give the tip of the last bone of a chain (fingertip, toe, top of the head).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets_m: np.ndarray
    is_end: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.intp)
        offsets = np.asarray(self.offsets_m, dtype=np.float64)
        count = len(self.names)
        is_end = (np.zeros(count, dtype=bool) if self.is_end is None
                  else np.asarray(self.is_end, dtype=bool))
        if parents.shape != (count,) or offsets.shape != (count, 3) or is_end.shape != (count,):
            raise MotionError(
                f"skeleton of {count} joints needs {count} parents, offsets and end flags; "
                f"got shapes {parents.shape}, {offsets.shape}, {is_end.shape}")
        if count == 0 or parents[0] != -1:
            raise MotionError("a skeleton needs a root joint first, with parent -1")
        if np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, count)):
            raise MotionError("skeleton joints must be ordered parents first, with one root")
        if len(set(self.names)) != count:
            duplicates = sorted({n for n in self.names if self.names.count(n) > 1})
            raise MotionError(f"skeleton joint names must be unique; repeated: {duplicates}")
        for name, value in (("parents", parents), ("offsets_m", offsets), ("is_end", is_end)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def joint_count(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """The index of a joint by name; raises MotionError naming the known joints."""
        try:
            return self._index_of[name]
        except KeyError:
            raise MotionError(
                f"no joint named {name!r}; this skeleton has: {', '.join(self.names)}") from None

    @cached_property
    def _index_of(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        kids: list[list[int]] = [[] for _ in self.names]
        for joint, parent in enumerate(self.parents[1:], start=1):
            kids[parent].append(joint)
        return tuple(tuple(k) for k in kids)

    @cached_property
    def depth_first(self) -> tuple[int, ...]:
        """Joints in the order a BVH hierarchy lists them: each subtree before the next."""
        order, stack = [], [0]
        while stack:
            joint = stack.pop()
            order.append(joint)
            stack.extend(reversed(self.children[joint]))
        return tuple(order)

    @cached_property
    def levels(self) -> tuple[np.ndarray, ...]:
        """Joints grouped by depth below the root, so FK can process a whole level at once."""
        depth = np.zeros(self.joint_count, dtype=np.intp)
        for joint in range(1, self.joint_count):
            depth[joint] = depth[self.parents[joint]] + 1
        return tuple(np.flatnonzero(depth == d) for d in range(1, int(depth.max(initial=0)) + 1))

    @cached_property
    def bone_lengths_m(self) -> np.ndarray:
        """Length of the rest offset of every joint (0 for the root)."""
        lengths = np.linalg.norm(self.offsets_m, axis=1)
        lengths[0] = 0.0
        return lengths

    def scaled(self, factor: float) -> Skeleton:
        """The same hierarchy with every offset multiplied by ``factor`` (unit conversion)."""
        return Skeleton(self.names, self.parents, self.offsets_m * factor, self.is_end)

    def with_offsets(self, offsets_m: np.ndarray) -> Skeleton:
        return Skeleton(self.names, self.parents, offsets_m, self.is_end)

    def same_as(self, other: Skeleton, atol_m: float = 1e-9) -> bool:
        """Same names, hierarchy, end flags and offsets (within ``atol_m``)."""
        return (self.names == other.names and np.array_equal(self.parents, other.parents)
                and np.array_equal(self.is_end, other.is_end)
                and np.allclose(self.offsets_m, other.offsets_m, atol=atol_m, rtol=0.0))

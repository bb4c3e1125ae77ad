"""Run every benchmark suite and print its figures (see the package docstring)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # every line out is a figure

from benchmarks import (
    audio,
    body,
    bvh_fk,
    camera_calibration,
    cameras,
    evaluate,
    render,
    retarget,
    session,
    trackers,
    tracking,
)
from clonemotion.atomicfile import write_atomic
from clonemotion.corpus import corpus_dir
from clonemotion.runtime import tune_allocator

SUITES = (bvh_fk, retarget, evaluate, body, trackers, tracking, cameras,
          camera_calibration, session, audio, render)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--corpus", type=Path, help="the corpus folder (default: "
                        "$CLONEMOTION_CORPUS or ../shared/corpus)")
    args = parser.parse_args(argv)
    tune_allocator()  # as the clonemotion command does; the peer runs in the same process
    corpus = args.corpus or corpus_dir()
    if corpus is None or not corpus.is_dir():
        given = f" ({corpus} is not a folder)" if corpus is not None else ""
        print(f"benchmarks need the real-data corpus{given}: pass --corpus DIR (the folder "
              "holding bvh/) or set CLONEMOTION_CORPUS", file=sys.stderr)
        return 2
    if args.json and not args.json.parent.is_dir():
        print(f"cannot write {args.json}: the folder {args.json.parent} does not exist",
              file=sys.stderr)
        return 2
    figures = []
    for suite in SUITES:
        for figure in suite.run(corpus):
            print(figure.line(), flush=True)
            figures.append(figure)
    if not figures:
        print(f"no benchmark data in {corpus}: it should hold the corpus's bvh/ folder",
              file=sys.stderr)
        return 2
    if args.json:
        write_atomic(args.json, json.dumps(
            [{"name": f.name, "value": f.value, "unit": f.unit} for f in figures], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

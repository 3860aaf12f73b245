"""A folder of numbered frame files (``frame_0.png``, ``frame_1.png``, ...; TIFF
pages alike): the files in the order of the number in their names, the order in
which ``caustic_frames.csv`` counts the frames."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from analysis.errors import ExperimentError

_FRAME_NUMBER = re.compile(r"^(.*?)(\d+)(\D*)$")


def numbered_pngs(
    folder: str | Path, suffixes: tuple[str, ...] = (".png",)
) -> list[Path]:
    """The ``.png`` frames (or those with another of ``suffixes``: TIFF) of a folder
    in the order of the number in their names.

    Every stem must read ``<prefix><number><suffix>`` with one prefix and suffix for
    all (the number is the last run of digits), and the numbers must be consecutive
    (any start): ``frame_0 ... frame_72`` come out 0, 1, ..., 72, whether padded or
    not. Frame k of the record is then the k-th file, as ``caustic_frames.csv``
    counts them.

    Raises
    ------
    ExperimentError
        No frames, a name without a number, several name patterns, a number used
        twice (``frame_1`` and ``frame_01``) or a missing number: the order (or the
        frame index of a file) would be a guess.
    """
    folder = Path(folder)
    files = [p for p in folder.iterdir() if p.suffix.lower() in suffixes]
    if not files:
        raise ExperimentError(f"{folder}: folder holds no {suffixes[0]} frames")
    ext = files[0].suffix
    parsed = {}
    for p in files:
        m = _FRAME_NUMBER.match(p.stem)
        if m is None:
            raise ExperimentError(
                f"{folder}: frame {p.name} has no number in its name; expected names"
                f" like frame_0{ext}, frame_1{ext}, ... (ordered by that number)"
            )
        parsed[p] = (m.group(1), int(m.group(2)), m.group(3))
    patterns = sorted({(a, c) for a, _, c in parsed.values()})
    if len(patterns) > 1:
        shown = ", ".join(f"{a}<n>{c}{ext}" for a, c in patterns[:3])
        raise ExperimentError(
            f"{folder}: frame names follow {len(patterns)} patterns ({shown}); "
            f"expected one, e.g. frame_<n>{ext}, so that the order is unambiguous"
        )
    by_number: dict[int, Path] = {}
    for p, (_, n, _) in parsed.items():
        if n in by_number:
            a, b = sorted((by_number[n].name, p.name))
            raise ExperimentError(
                f"{folder}: frames {a} and {b} have the same number {n}; expected"
                " one file per frame number"
            )
        by_number[n] = p
    numbers = sorted(by_number)
    gaps = np.flatnonzero(np.diff(numbers) != 1)
    if gaps.size:
        k = numbers[gaps[0]] + 1
        raise ExperimentError(
            f"{folder}: frame number {k} is missing (frames {numbers[0]} to"
            f" {numbers[-1]}); expected consecutive numbers, or the frames after it"
            " would get the wrong frame times"
        )
    return [by_number[n] for n in numbers]

"""``sulcus-lab report DIR [DIR ...]``: a static ``report.html`` in each processed
folder and, for a batch, an ``index.html`` linking them (see :mod:`sulcus_lab.report`).

DIR is an experiment folder processed by ``sulcus-lab process`` (its ``processed/``
is used), a processed folder itself, or a folder of such experiment folders (a
batch: each gets its page, and the index goes into DIR). The pages open from the
file system in any browser: no server, no network.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sulcus_lab.errors import PipelineInputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "dirs",
        nargs="+",
        type=Path,
        metavar="DIR",
        help="processed experiment folder(s), or one folder holding several",
    )
    parser.add_argument(
        "--index",
        type=Path,
        default=None,
        help="where to write the batch index (default: index.html in the batch "
        "folder, or in the folders' common parent for several DIRs)",
    )
    parser.add_argument("--title", default=None, help="title of the batch index")


def _folders(dirs: list[Path]) -> tuple[list[Path], Path | None]:
    from sulcus_lab.report.collect import processed_folder
    from sulcus_lab.report.html import INDEX_NAME, batch_folders

    if len(dirs) == 1:
        d = dirs[0]
        if not d.is_dir():
            raise PipelineInputError(f"{d}: no such folder")
        try:
            processed_folder(d)
        except PipelineInputError:
            inside = batch_folders(d)
            if not inside:
                raise
            return inside, d / INDEX_NAME
        return [d], None
    return dirs, None


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.report.html import write_reports

    folders, index = _folders(list(args.dirs))
    pages = write_reports(folders, index=args.index or index, title=args.title)
    for p in pages:
        print(f"wrote {p}")
    return 0

"""Writing the static HTML report: ``report.html`` per processed folder, ``index.html``
per batch (leaf module: Jinja2 lives here).

The pages are rendered from the package's templates (``sulcus_lab/report/templates``)
with autoescaping on, written atomically, and need no server and no network: the CSS
is inline, the figures are embedded, and the data files are relative links.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from sulcus_lab.io.atomic import atomic_file
from sulcus_lab.report.collect import FolderReport, collect, processed_folder
from sulcus_lab.version import __version__

REPORT_NAME = "report.html"
INDEX_NAME = "index.html"


def _environment():
    import jinja2  # Jinja2 only when a report is written

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("sulcus_lab.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=False,
        lstrip_blocks=False,
    )
    env.filters["filesize"] = _filesize
    return env


def _filesize(n: int) -> str:
    size = float(n)
    for unit in ("B", "kB", "MB", "GB"):
        if size < 1000 or unit == "GB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1000
    return f"{n} B"


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


def render_report(report: FolderReport, index_href: str | None = None) -> str:
    """The HTML text of one folder's page."""
    return (
        _environment()
        .get_template("report.html.j2")
        .render(r=report, written=_now(), version=__version__, index_href=index_href)
    )


def write_report(folder: str | os.PathLike[str], index: Path | None = None) -> Path:
    """Write ``report.html`` into the processed folder of ``folder`` (the folder
    itself or ``folder/processed``); ``index`` is the batch index to link back to.
    Returns the page's path."""
    report = collect(folder)
    href = None
    if index is not None:
        href = Path(os.path.relpath(index, report.processed)).as_posix()
    path = report.processed / REPORT_NAME
    with atomic_file(path, "wb") as fh:
        fh.write(render_report(report, href).encode("utf-8"))
    return path


def render_index(title: str, index: Path, reports: Sequence[FolderReport]) -> str:
    """The HTML text of a batch index at ``index`` listing ``reports``."""
    entries = [
        {
            "title": r.title,
            "href": Path(
                os.path.relpath(r.processed / REPORT_NAME, index.parent)
            ).as_posix(),
            "events": r.events,
            "n_figures": len(r.figures),
            "warnings": r.warnings
            + [f"{k}: skipped: {v}" for k, v in r.skipped.items()],
        }
        for r in reports
    ]
    return (
        _environment()
        .get_template("index.html.j2")
        .render(title=title, entries=entries, written=_now(), version=__version__)
    )


def batch_folders(root: str | os.PathLike[str]) -> list[Path]:
    """The processed experiment folders directly inside ``root`` (each holding
    ``processed/summary.json``), sorted by name."""
    return sorted(
        p for p in Path(root).iterdir() if (p / "processed" / "summary.json").is_file()
    )


def write_reports(
    folders: Iterable[str | os.PathLike[str]],
    index: str | os.PathLike[str] | None = None,
    title: str | None = None,
) -> list[Path]:
    """Write each folder's ``report.html`` and, with ``index`` (or for more than
    one folder: ``index.html`` in their common parent), the batch index. Returns
    the pages written (the index last)."""
    folders = [Path(f) for f in folders]
    if index is None and len(folders) > 1:
        parents = [processed_folder(f).parent.parent for f in folders]
        index = Path(os.path.commonpath([p.resolve() for p in parents])) / INDEX_NAME
    index = Path(index) if index is not None else None
    pages = [write_report(f, index) for f in folders]
    if index is not None:
        reports = [collect(f) for f in folders]
        text = render_index(title or index.parent.name, index, reports)
        with atomic_file(index, "wb") as fh:
            fh.write(text.encode("utf-8"))
        pages.append(index)
    return pages

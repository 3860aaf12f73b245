"""The static HTML report: ``report.html`` of a processed twin and ``index.html`` of a
batch pass the strict HTML check, show every section with the summary's numbers, and
link only to files that exist; the checker itself rejects what it must."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import pytest

from sulcus_lab.cli.app import main
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.report.check import check_html
from sulcus_lab.report.html import write_reports
from sulcus_lab.synth.twin import SynthParams, make_twin

SECTIONS = ("events", "fits", "fig4", "figures", "warnings", "provenance", "files")


@pytest.fixture(scope="module")
def processed(tmp_path_factory) -> Path:
    """A processed quick twin (one cycle) with a compare/ folder holding a Fig. 4
    and a comparison record, as `compare` writes them."""
    root = tmp_path_factory.mktemp("batch")
    p = SynthParams.quick(n_cycles=1)
    make_twin(root / "twin-a", params=dataclasses.replace(p, name="twin a"), seed=2)
    process_folder(root / "twin-a", progress=False, say=lambda m: None)
    compare = root / "twin-a" / "processed" / "compare"
    compare.mkdir()
    shutil.copy(
        compare.parent / "raster_history.png", compare / "caustic_comparison.png"
    )
    (compare / "comparison.json").write_text(
        json.dumps(
            {
                "force_fit": {
                    "scale": 280.5,
                    "scale_err": 0.25,
                    "offset_N": 0.04,
                    "offset_err_N": 0.0025,
                },
                "provenance": {
                    "command_line": "sulcus-lab compare twin-a --sim b.h5",
                    "git_commit": "0123abc",
                    "inputs": {"b.h5": "ff00"},
                },
            }
        )
    )
    return root / "twin-a"


def _page(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    result = check_html(text)
    assert result.ok, "\n".join(result.problems)
    for link in result.local_links:
        assert (path.parent / link).exists(), f"{path.name} links to missing {link}"
    return text


def test_report_of_a_processed_folder(processed):
    (page,) = write_reports([processed])
    assert page == processed / "processed" / "report.html"
    text = _page(page)
    for sid in SECTIONS:
        assert f'id="{sid}"' in text, sid
    summary = json.loads((processed / "processed" / "summary.json").read_text())
    ev = summary["cycles"][0]["sulcus_event"]
    assert f"{ev['gap_mm']:.4g}" in text and f"{ev['force_jump_N']:.4g}" in text
    pngs = sorted((processed / "processed").rglob("*.png"))
    figures = text.split('id="figures"')[1].split('id="warnings"')[0]
    assert figures.count('src="data:image/png;base64,') == len(pngs) >= 5
    fig4 = text.split('id="fig4"')[1].split('id="figures"')[0]
    assert "compare/caustic_comparison.png" in fig4 and "raster_history.png" in fig4
    # the fit with its standard error, and the provenance of both steps
    assert re.search(r"force fit: scale.*280\.5.*± 0\.25", text, re.S)
    assert "sulcus-lab compare twin-a --sim b.h5" in text
    for name, digest in summary["provenance"]["inputs"].items():
        assert digest in text, name
    for f in (
        "results.h5",
        "summary.json",
        "compare/comparison.json",
        "../caustic_frames.csv",
        "../laser_profile.csv",
    ):
        assert f'href="{f}"' in text, f


def test_warnings_are_shown_escaped(processed, tmp_path):
    copy = tmp_path / "twin"
    shutil.copytree(processed, copy)
    s_path = copy / "processed" / "summary.json"
    summary = json.loads(s_path.read_text())
    summary["warnings"] = ["caustic: frame 3 <saturated> & clipped", "force: drift"]
    s_path.write_text(json.dumps(summary))
    text = _page(write_reports([copy])[0])
    block = text.split('id="warnings"')[1].split('id="provenance"')[0]
    assert "frame 3 &lt;saturated&gt; &amp; clipped" in block
    assert "force: drift" in block and "Warnings (2)" in text
    assert "No warnings" not in block


def test_batch_index(processed, tmp_path):
    batch = tmp_path / "batch"
    for name in ("run-1", "run-2"):
        shutil.copytree(processed, batch / name)
    assert main(["report", str(batch)]) == 0
    index = batch / "index.html"
    text = _page(index)
    for name in ("run-1", "run-2"):
        assert f'href="{name}/processed/report.html"' in text
        report = _page(batch / name / "processed" / "report.html")
        assert 'href="../../index.html"' in report


def test_report_of_an_unprocessed_folder_is_an_input_error(tmp_path, capsys):
    (tmp_path / "exp").mkdir()
    assert main(["report", str(tmp_path / "exp")]) == 2
    assert "no summary.json" in capsys.readouterr().err


GOOD = (
    '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>t</title>'
    "</head><body>{}</body></html>"
)


def test_checker_accepts_a_minimal_page():
    assert check_html(GOOD.format('<p id="a">x<br><a href="#a">a</a></p>')).ok


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("<div><p>x</div>", "closes <p>"),
        ("<p>x", "</body> closes <p>"),
        ("<table><td>x</td></table>", "<td> inside <table>"),
        ("<p><div>x</div></p>", "block element <div> inside <p>"),
        ('<p id="a">x</p><p id="a">y</p>', "id 'a' used twice"),
        ('<a href="#nowhere">x</a>', "no element has that id"),
        ('<img src="a.png">', "<img> without alt"),
        ('<img src="https://cdn.example/a.png" alt="">', "fetches from the network"),
        ("<blink>x</blink>", "unknown element <blink>"),
        ("<br></br>", "a void element has no end tag"),
        ('<p class="a" class="b">x</p>', "attribute 'class' twice"),
        ("<li>x</li>", "<li> inside <body>"),
    ],
    ids=lambda v: v[:24] if isinstance(v, str) else v,
)
def test_checker_rejects(body, problem):
    result = check_html(GOOD.format(body))
    assert any(problem in p for p in result.problems), result.problems


def test_checker_needs_doctype_lang_charset_title():
    problems = check_html("<html><head></head><body></body></html>").problems
    for what in ("before <!DOCTYPE html>", "without lang", "charset", "<title>"):
        assert any(what in p for p in problems), what


def test_process_of_a_batch_writes_the_reports_and_the_index(processed, tmp_path):
    batch = tmp_path / "lab"
    for name in ("exp-1", "exp-2"):
        shutil.copytree(
            processed, batch / name, ignore=shutil.ignore_patterns("processed")
        )
    assert (
        main(["process", "--no-progress", str(batch / "exp-1"), str(batch / "exp-2")])
        == 0
    )
    text = _page(batch / "index.html")
    for name in ("exp-1", "exp-2"):
        assert f'href="{name}/processed/report.html"' in text
        _page(batch / name / "processed" / "report.html")

"""The README's main command, in its reduced form: `sulcus-lab demo --quick`: its
report links figures that exist and quotes the numbers the pipeline computed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from sulcus_lab.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
FAMILY = ROOT / "benchmarks" / "results" / "strip_family_summary.json"


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "demo"
    assert main(["demo", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out, (out / "report.md").read_text()


def rows(report: str) -> dict[str, str]:
    """The report's number tables as ``{quantity: value}``."""
    return dict(re.findall(r"^\| (.+?) \| (.+?) \|$", report, flags=re.M))


def test_every_linked_figure_exists_and_is_a_png(demo, png_size):
    out, report = demo
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) >= 10, links
    for link in links:
        width, height = png_size(out / link)
        assert width > 100 and height > 100, link
    for heading in ("Fig. 2", "Fig. 4", "ray-tracing", "Biot"):
        assert heading in report


@pytest.mark.parametrize(("name", "n_cycles"), [("sample-b", 3), ("sample-a", 2)])
def test_the_report_quotes_the_processed_events(demo, name, n_cycles):
    out, report = demo
    summary = json.loads((out / name / "processed" / "summary.json").read_text())
    table = rows(report)
    assert len(summary["cycles"]) == n_cycles
    for c in summary["cycles"]:
        ev = c["sulcus_event"]
        key = f"{name} cycle {c['index']}"
        quoted = table[f"{key}: sulcus event time (s), gap (mm), jump (N)"]
        assert quoted == (
            f"{ev['time_s']:.3f}, {ev['gap_mm']}, {ev['force_jump_N']:.4f}"
        )
        ca = c["caustic"]
        assert table[f"{key}: caustic formation / vanishing gap (mm)"] == (
            f"{ca['formation_gap_mm']} / {ca['vanishing_gap_mm']}"
        )


def test_fig4_is_on_sample_b_first(demo):
    _, report = demo
    assert report.index("Simulated against measured, sample-b") < report.index(
        "Simulated against measured, sample-a"
    )


@pytest.mark.parametrize("name", ["sample-b", "sample-a"])
def test_the_report_quotes_the_comparison_it_wrote(demo, name):
    out, report = demo
    compare = out / name / "processed" / "compare"
    doc = json.loads((compare / "comparison.json").read_text())
    ff, table = doc["force_fit"], rows(report)
    assert table[f"{name} force scale (N per unit of mu0 L_s)"] == (
        f"{ff['scale']:.2f} ± {ff['scale_err']:.2f}"
    )
    assert table[f"{name} chi2_red, points"] == (
        f"{ff['chi2_red']:.2f}, {ff['n_points']}"
    )
    assert float(table[f"{name} mean NCC"]) == pytest.approx(
        doc["caustic_match"]["ncc_mean"]
    )
    for fig in doc["figures"]:
        assert (compare / fig).is_file()


def test_the_family_limits_come_from_the_recorded_benchmark(demo):
    _, report = demo
    rec = json.loads(FAMILY.read_text())["summary"]
    biot, tpoint = rec["biot_limit"], rec["t_point_limit"]
    assert f"Loading-fold strain → {biot['limit']:.4f} ± {biot['stderr']:.4f}" in report
    assert (
        f"unloading-corner strain → {tpoint['limit']:.4f} ± "
        f"{tpoint['stderr']:.4f}" in report
    )


def test_demo_writes_the_html_report(demo):
    from sulcus_lab.report.check import check_html

    out, _ = demo
    for sample in ("sample-b", "sample-a"):  # every bundled sample has its page
        page = out / sample / "processed" / "report.html"
        result = check_html(page.read_text(encoding="utf-8"))
        assert result.ok, result.problems
        assert "compare/caustic_comparison.png" in result.local_links  # Fig. 4
        for link in result.local_links:
            assert (page.parent / link).exists(), link
    index = check_html((out / "index.html").read_text(encoding="utf-8"))
    assert index.ok, index.problems
    assert {"sample-b/processed/report.html", "sample-a/processed/report.html"} <= set(
        index.local_links
    )

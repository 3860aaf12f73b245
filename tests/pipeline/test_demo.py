"""The README's main command, in its reduced form: `sulcus-lab demo --quick`."""

from __future__ import annotations

import re

from sulcus_lab.cli import main


def test_demo_quick_writes_a_report_whose_figures_exist(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--out", str(out), "--no-progress"]) == 0
    report = (out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) >= 10, links
    missing = [p for p in links if not (out / p).exists()]
    assert not missing, missing
    for heading in ("Fig. 2", "Fig. 4", "ray-tracing", "Biot"):
        assert heading in report
    # the bundled sample's events are in the report (one line per cycle)
    assert report.count("sulcus event time") == 2

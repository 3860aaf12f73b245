"""docs/claims.md and the README's verdict summary against their records
(``benchmarks/make_claims_doc.py``): every number is the one its record gives, the
check fails on a changed one, an absent record makes its claim "not computed yet", and
the summary counts the verdicts."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "make_claims_doc.py"


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_claims_doc", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module


gen = _load()


def test_committed_doc_and_readme_summary_match_the_records():
    problems = gen.check(gen.DOC, gen.TEMPLATE, gen.RESULTS, gen.README)
    assert not problems, (
        "docs/claims.md or README's summary differs from benchmarks/results/ "
        f"(regenerate with `{gen.COMMAND}`):\n" + "\n".join(problems)
    )


def test_every_claim_of_the_template_has_a_verdict_category():
    doc, summary = gen.render(
        gen.TEMPLATE.read_text(), gen.gen.load_records(gen.RESULTS)
    )
    _, claims = gen.parse(gen.TEMPLATE.read_text())
    assert len(claims) >= 15
    filled = [gen.fill_claim(c, gen.gen.load_records(gen.RESULTS)) for c in claims]
    assert all(c.category in gen.CATEGORIES for c in filled)
    assert len(summary) == 5
    counted = sum(int(line.split("**")[1]) for line in summary[:4])
    assert counted == len(claims)


def test_an_altered_number_in_a_copy_of_the_doc_is_caught(tmp_path):
    records = gen.gen.load_records(gen.RESULTS)
    value = records["halfspace.json"]["summary"]["crease_strain"]
    shown = gen.gen.format_value(value, ".4f")
    doc = gen.DOC.read_text()
    assert shown in doc
    altered = tmp_path / "claims.md"
    altered.write_text(doc.replace(shown, gen.gen.format_value(value + 1e-3, ".4f"), 1))
    problems = gen.check(altered, gen.TEMPLATE, gen.RESULTS, None)
    assert problems and "records:" in problems[0]
    assert gen.main(["--check", "--out", str(altered), "--readme", "-"]) == 1


TEMPLATE = """\
# Claims

{{table}}

{{details}}

{{claim 1}}
title: A strain
section: main text
quote: the strain is 0.35
command: python fake.py
number: {{fake.json:summary.strain:.3f}} ± {{fake.json:summary.err:.3f}}
verdict: {{=judge(fake.json:summary.strain, 0.35, fake.json:summary.err)}}: as measured
figure: benchmarks/results/fake.png
{{end}}

{{claim 2}}
title: Another
section: SI
quote: it is 3
command: python other.py
number: {{other.json:summary.x:.1f}}
verdict: {{=judge(other.json:summary.x, 3.0, 0.1, 2)}}
figure: —
{{end}}
"""


def _results(folder: Path, **records: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in records.items():
        (folder / f"{name}.json").write_text(json.dumps(data))
    return folder


def test_verdicts_follow_the_records_and_absent_records_are_named(tmp_path):
    tpl = tmp_path / "claims.md.in"
    tpl.write_text(TEMPLATE)
    res = _results(tmp_path / "r1", fake={"summary": {"strain": 0.351, "err": 0.001}})
    doc, summary = gen.render(tpl.read_text(), gen.gen.load_records(res))
    assert "0.351 ± 0.001" in doc
    assert "**Verdict:** holds: as measured" in doc
    assert "not computed yet (record other.json missing: run `python other.py`)" in doc
    assert summary[0].startswith("- **1** of the paper's claims hold: 1.")
    assert summary[3].startswith("- **1** of the paper's claims are not computed")
    # a value 3 errors away flips the verdict
    res2 = _results(tmp_path / "r2", fake={"summary": {"strain": 0.356, "err": 0.001}},
                    other={"summary": {"x": 3.05}})  # fmt: skip
    doc2, summary2 = gen.render(tpl.read_text(), gen.gen.load_records(res2))
    assert "**Verdict:** does not hold in this model: as measured" in doc2
    assert summary2[2].startswith(
        "- **1** of the paper's claims do not hold in this model: 1."
    )


def test_a_record_without_the_key_is_not_computed_and_says_which_key(tmp_path):
    tpl = tmp_path / "claims.md.in"
    tpl.write_text(TEMPLATE)
    res = _results(tmp_path / "r", fake={"summary": {"strain": 0.35}},
                   other={"summary": {"x": 3.0}})  # fmt: skip
    doc, _ = gen.render(tpl.read_text(), gen.gen.load_records(res))
    assert "not computed yet (the record lacks" in doc
    assert "'err'" in doc


def test_a_verdict_outside_the_categories_is_an_error(tmp_path):
    bad = TEMPLATE.replace(
        "verdict: {{=judge(other.json:summary.x, 3.0, 0.1, 2)}}", "verdict: probably"
    )
    res = _results(tmp_path / "r", fake={"summary": {"strain": 0.35, "err": 0.01}},
                   other={"summary": {"x": 3.0}})  # fmt: skip
    with pytest.raises(gen.gen.TemplateError, match="probably"):
        gen.render(bad, gen.gen.load_records(res))


def test_readme_summary_goes_under_the_first_paragraph_and_changes_nothing_else():
    readme = "# Title\n\nFirst paragraph\nstill first.\n\n## Next\n\ntext\n"
    out = gen.readme_with_summary(readme, ["- a", "- b"])
    lines = out.splitlines()
    i = lines.index(gen.SUMMARY_BEGIN)
    assert lines[: i - 1] == ["# Title", "", "First paragraph", "still first."]
    assert lines[i + 1 : i + 3] == ["- a", "- b"]
    rest = [
        x for x in lines if x not in (gen.SUMMARY_BEGIN, gen.SUMMARY_END, "- a", "- b")
    ]
    assert [x for x in rest if x] == [x for x in readme.splitlines() if x]
    # regenerating replaces the block in place
    again = gen.readme_with_summary(out, ["- c"])
    assert "- a" not in again and "- c" in again
    assert again.count(gen.SUMMARY_BEGIN) == 1


def test_main_writes_doc_and_readme_into_copies(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copyfile(gen.README, readme)
    out = tmp_path / "claims.md"
    assert gen.main(["--out", str(out), "--readme", str(readme)]) == 0
    assert gen.check(out, gen.TEMPLATE, gen.RESULTS, readme) == []


def _script(name: str) -> ModuleType:
    """A benchmark script as a module (benchmarks/ on sys.path for its imports)."""
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        spec = importlib.util.spec_from_file_location(
            f"bench_{name}", SCRIPT.parent / f"{name}.py"
        )
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(SCRIPT.parent))


def test_the_speeds_zero_crossing_is_exact_on_a_line_and_its_error_covers_noise():
    import numpy as np

    ray = _script("rayleigh")
    e = np.array([0.37, 0.44, 0.45])
    z = ray.zero_crossing(e, 2.1 * (0.4563 - e))
    assert z["strain"] == pytest.approx(0.4563, abs=1e-12)
    assert z["stderr"] < 1e-12
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(200):
        v2 = 2.1 * (0.4563 - e) + rng.normal(0, 2e-3, e.size)
        z = ray.zero_crossing(e, v2)
        hits += abs(z["strain"] - 0.4563) <= 2 * z["stderr"]
    # one residual degree of freedom: the t distribution's 2-sigma coverage is ~70 %
    assert 0.55 < hits / 200 < 0.9


def test_the_shrinking_laws_fit_recovers_a_power_law():
    import numpy as np

    cc = _script("claims_computations")
    x = np.geomspace(1e-3, 1e-1, 30)
    fit = cc.loglog_fit(x, 0.09 * x**0.82)
    assert fit["exponent"] == pytest.approx(0.82, abs=1e-12)
    assert fit["prefactor"] == pytest.approx(0.09, rel=1e-10)

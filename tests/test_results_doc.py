"""docs/results.md against its records: every number in the doc is the one its record
gives (``benchmarks/make_results_doc.py``), and the check does fail on a changed one."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "make_results_doc.py"


def _load() -> ModuleType:
    """The generator script as a module (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location("make_results_doc", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # dataclasses look the module up
    spec.loader.exec_module(module)
    return module


gen = _load()


def _load_script(name: str) -> ModuleType:
    """A benchmark script as a module (to build records the way it does)."""
    path = SCRIPT.parent / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_doc_matches_its_records():
    problems = gen.check(gen.DOC, gen.TEMPLATE, gen.RESULTS)
    assert not problems, (
        "docs/results.md differs from benchmarks/results/ (regenerate with "
        f"`{gen.COMMAND}`):\n" + "\n".join(problems)
    )


def test_an_altered_number_in_a_copy_of_the_doc_is_caught(tmp_path):
    records = gen.load_records(gen.RESULTS)
    value = records["halfspace.json"]["summary"]["crease_strain"]
    shown = gen.format_value(value, ".5f")
    doc = gen.DOC.read_text()
    assert shown in doc
    altered = tmp_path / "results.md"
    wrong = gen.format_value(value + 1e-5, ".5f")
    altered.write_text(doc.replace(shown, wrong, 1))
    problems = gen.check(altered, gen.TEMPLATE, gen.RESULTS)
    assert len(problems) == 1
    assert f"{wrong} (records: {shown})" in problems[0]
    assert gen.main(["--check", "--out", str(altered)]) == 1


def _write(folder: Path, name: str, data: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps(data))


TEMPLATE = """\
# Title

## Present
{{requires fake.json=python fake.py}}

Strain {{fake.json:summary.strain:.4f}} ± {{fake.json:summary.err:.1e}}, n =
{{fake.json:summary.n:,d}}, ok {{fake.json:summary.ok}}, gone
{{fake.json:summary.none}}. Row B=1e-10: {{fake.json:rows[B=1e-10].value:.2f}}; last
{{fake.json:rows[-1].value:.2f}};
difference {{=sub(fake.json:rows[0].value, fake.json:rows[1].value):+.2f}}; slope
{{=loglog_slope(fake.json:rows, B, value):.2f}}; largest
{{=max(fake.json:rows[*].value):.1f}}; optional {{fake.json:summary.nothing?:.2f}}.

| B | value | twin |
| --- | --- | --- |
{{for r in fake.json:rows}}
| {{r:B:.0e}} | {{r:value:.2f}} | {{fake.json:twins[B=@r.B].name}} |
{{end}}

## Absent
{{requires other.json=python other.py --full}}

This {{other.json:x}} is never rendered.

### Absent too
{{requires fake.json=python fake.py}}

{{other.json:y}}

## After
{{requires fake.json=python fake.py}}

Still here: {{fake.json:summary.n:d}}.
"""

FAKE = {
    "summary": {
        "strain": 0.35247375,
        "err": -0.000204,
        "n": 12817,
        "ok": True,
        "none": None,
    },  # fmt: skip
    "rows": [
        {"B": 1e-9, "value": 8.0},
        {"B": 1e-10, "value": 4.0},
        {"B": 1e-11, "value": 2.0},
    ],  # fmt: skip
    "twins": [
        {"B": 1e-9, "name": "a"},
        {"B": 1e-10, "name": "b"},
        {"B": 1e-11, "name": "c"},
    ],  # fmt: skip
}


def test_fake_records_fill_the_template(tmp_path):
    _write(tmp_path, "fake.json", FAKE)
    text = gen.render(TEMPLATE, gen.load_records(tmp_path))
    flat = " ".join(text.split())  # paragraphs are re-wrapped
    assert text.startswith(gen.HEADER + "\n# Title\n")
    assert "Strain 0.3525 ± −2.0e-4, n = 12 817, ok yes, gone —." in flat
    assert "Row B=1e-10: 4.00; last 2.00; difference +4.00; slope 0.30;" in flat
    assert "largest 8.0; optional —." in flat
    assert "| 1e-9 | 8.00 | a |\n| 1e-10 | 4.00 | b |\n| 1e-11 | 2.00 | c |\n" in text
    absent = (
        "## Absent *Not recorded yet: run `python other.py --full` (writes "
        "`benchmarks/results/other.json`).* ## After"
    )
    assert absent in flat
    assert "never rendered" not in text and "Absent too" not in text
    assert "{{" not in text
    assert "Still here: 12817." in text
    assert all(len(line) <= gen.WIDTH for line in text.splitlines()[1:])


def test_every_unfillable_placeholder_is_reported(tmp_path):
    _write(tmp_path, "fake.json", {**FAKE, "summary": {"n": 3}})
    with pytest.raises(gen.TemplateError) as err:
        gen.render(TEMPLATE, gen.load_records(tmp_path))
    problems = err.value.problems
    assert any("summary.strain" in p and "no field 'strain'" in p for p in problems)
    assert any("summary.ok" in p for p in problems)
    assert all(p.startswith("template line ") for p in problems)


def test_records_without_a_command_line_are_named():
    records = {"a.json": {"command": "python a.py"}, "b.json": {"commands": ["x"]},
               "c.json": {"provenance": {"command_line": "sulcus-lab solve"}},
               "d.json": {"machine": {}}}  # fmt: skip
    assert gen.without_command(records) == ["d.json"]


def test_ambiguous_selector_is_an_error(tmp_path):
    _write(tmp_path, "fake.json", {"rows": [{"k": 1}, {"k": 1}]})
    with pytest.raises(gen.TemplateError, match="matches 2 items"):
        gen.render("{{fake.json:rows[k=1].k}}", gen.load_records(tmp_path))


def test_main_writes_and_checks_in_tmp(tmp_path):
    results = tmp_path / "results"
    _write(results, "fake.json", FAKE)
    template = tmp_path / "doc.md.in"
    template.write_text(TEMPLATE)
    out = tmp_path / "doc.md"
    argv = ["--results", str(results), "--template", str(template), "--out", str(out)]
    assert gen.main(["--check", *argv]) == 1  # no doc yet
    assert gen.main(argv) == 0
    assert gen.main(["--check", *argv]) == 0
    out.write_text(out.read_text().replace("12 817", "12 818"))
    assert gen.main(["--check", *argv]) == 1
    (results / "fake.json").write_text(json.dumps({"summary": {}}))
    assert gen.main(argv) == 2


@pytest.mark.parametrize(
    ("value", "spec", "shown"),
    [
        (-0.0012128, ".1e", "−1.2e-3"),
        (12160.0, ".0e", "1e4"),
        (7291, ",d", "7 291"),
        (3.0, "d", "3"),
        (0.9085 / 0.9 - 1, "+.1%", "+0.9%"),
        (None, ".3f", "—"),
        (False, "", "no"),
        ("pardiso", "", "pardiso"),
    ],
)
def test_format_value(value, spec, shown):
    assert gen.format_value(value, spec) == shown


def _solver_records(folder: Path) -> None:
    """Records shaped like benchmarks/solver_speed.py, solver_speed_scenes.py and
    critical_strains.py write them (one failed case, one incomplete ladder)."""
    diff = {
        "fold_Delta": 0.0,
        "fold_strain": 0.0,
        "same_event_kinds": True,
        "same_events": True,
    }
    cases = [
        {"B": 1e-7, "solver": "superlu-colamd", "mesh": "10", "unknowns": 7291,
         "wall_s": 300.0, "factorizations_per_point": 3.5,
         "index_decided_by_inertia": 1.0, "peak_rss_MB": 410.0},
        {"B": 1e-7, "solver": "pardiso", "mesh": "10", "unknowns": 7291,
         "wall_s": 100.0, "factorizations_per_point": 1.25,
         "index_decided_by_inertia": 0.5, "peak_rss_MB": 380.0},
        {"B": 1e-7, "solver": "superlu", "mesh": "10", "error": "Traceback ..."},
    ]  # fmt: skip
    comparison = [
        {"B": 1e-7, "mesh": "10", "solver": "superlu-colamd", "wall_s": 300.0,
         "speedup_vs_baseline": 1.0, "difference_from_baseline": diff},
        {"B": 1e-7, "mesh": "10", "solver": "pardiso", "wall_s": 100.0,
         "speedup_vs_baseline": 3.0, "speedup_at_equal_machine_speed": 2.5,
         "difference_from_baseline": {"fold_Delta": 2e-9, "fold_strain": -3e-8,
                                      "same_event_kinds": True,
                                      "same_events": True}},
        {"B": 1e-7, "mesh": "10", "solver": "superlu", "wall_s": None,
         "speedup_vs_baseline": None,
         "difference_from_baseline": {"fold_Delta": None, "fold_strain": None,
                                      "same_event_kinds": False,
                                      "same_events": False}},
    ]  # fmt: skip
    speed = {"baseline": "superlu-colamd", "comparison": comparison, "cases": cases}
    _write(folder, "solver_speed.json", speed)
    runs = {"superlu-colamd": {"wall_s": 9.0}, "pardiso": {"wall_s": 3.0}}
    _write(folder, "solver_speed_scenes.json",
           {"rows": [{"scene": "biot", "runs": runs, "speedup": 3.0},
                     {"scene": "halfspace", "runs": {"pardiso": {"error": "x"}},
                      "speedup": None}]})  # fmt: skip
    analysis = [
        {"B": 1e-10, "alpha_ladder": [0.4528, 0.4530, 0.4531], "order": 1.0,
         "limit": 0.4532, "mesh_error": 1e-4, "kappa_ladder": [0.4528, 0.4529, 0.4533],
         "p2b_p1dg": 0.4527, "error_budget": 6e-4, "difference_from_biot": -0.0031},
        {"B": 1e-12, "alpha_ladder": [0.4512, None, None],
         "kappa_ladder": [None, None, None], "p2b_p1dg": None},
    ]  # fmt: skip
    cs = _load_script("critical_strains")
    tcells = [
        {"B": B, "kind": "tpoint", "ds_max": ds, "h_min_factor": f,
         "Delta_T": d, "strain_smooth_at_T": e}
        for B, ds, f, d, e in [
            (1e-8, 1.0, 10.0, 0.40120, 0.3711), (1e-8, 0.3, 10.0, 0.40120, 0.3711),
            (1e-8, 0.3, 20.0, 0.40160, 0.3705), (1e-8, 0.3, 40.0, 0.40170, 0.3703),
            (1e-9, 0.3, 10.0, 0.41357, 0.3589),
        ]
    ]  # fmt: skip
    _write(folder, "critical_strains.json",
           {"analysis": analysis, "biot_strain": 0.4563109873,
            "tpoint": cs.tpoint_analysis(tcells)})  # fmt: skip


def test_solver_sections_fill_from_records_shaped_like_the_scripts(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(gen.RESULTS, results, ignore=shutil.ignore_patterns("*.png"))
    _solver_records(results)
    text = gen.render(gen.TEMPLATE.read_text(), gen.load_records(results))
    assert "Not recorded yet: run `python benchmarks/solver_speed.py`" not in text
    row = "| 1e-7 | pardiso | 10 | 7 291 | 100 | 3.00× | 2.50× | 1.25 | 50% | 380 |"
    assert row in text
    assert "| +2.0e-9 | −3.0e-8 | yes |" in text
    assert "| 1e-7 | superlu | 10 | — | — | —× | —× | — | — | — | — | — | no |" in text
    assert "| biot | 9.0 | 3.0 | 3.00× |" in text
    assert "| halfspace | — | — | —× |" in text
    assert "| 1e-10 | 0.45280 / 0.45300 / 0.45310 | 1.00 | 0.45320 | 0.00060 |" in text
    assert (
        "| 1e-12 | 0.45120 / — / — | — | — | — | — | — / — / — | — / — / — "
        "| — / — / — (—) | — / — |"
    ) in text
    # the T point: Delta_T 0.40120, 0.40160, 0.40170 for h_min = l_r/10, /20, /40:
    # changes 4e-4 then 1e-4, order 2, limit 0.40170 + 1e-4/3
    assert (
        "| 1e-8 | 0.40120 / 0.40120 / — / — | 0.0e0 | 0.40120 / 0.40160 / 0.40170 "
        "| 2.00 | 0.40173 |"
    ) in text
    assert "| 1e-9 | — / 0.41357 / — / — | — | 0.41357 / — / — | — |" in text


def test_every_record_names_the_command_that_wrote_it_and_the_script_exists():
    records = gen.load_records(gen.RESULTS)
    assert gen.without_command(records) == []
    for name, rec in records.items():
        commands = rec.get("commands") or [
            rec.get("command") or rec["provenance"]["command_line"]
        ]
        for command in commands:
            if command.startswith("python benchmarks/"):
                assert (ROOT / command.split()[1]).is_file(), (name, command)


def test_every_record_the_doc_requires_is_present_with_its_writer():
    required = [
        pair
        for line in gen.TEMPLATE.read_text().splitlines()
        for pair in gen.requirements(line)
    ]
    assert required
    for name, command in required:
        words = command.split()
        assert words[0] == "python" and (ROOT / words[1]).is_file(), command
        assert (gen.RESULTS / name).is_file(), f"{name}: run `{command}`"
    assert "Not recorded yet" not in gen.DOC.read_text()


def test_spread_is_the_range_of_a_list():
    records = {"r.json": {"rows": [{"x": 3.0}, {"x": 1.0}, {"x": 2.5}]}}
    assert gen.derived("spread(r.json:rows[*].x)", records, {}) == 2.0


def test_a_derived_quantity_of_a_missing_optional_field_is_missing():
    records = {"r.json": {"a": 3.0, "b": None}}
    assert gen.derived("div(r.json:a, 2)", records, {}) == 1.5
    assert gen.derived("div(r.json:c?, 2)", records, {}) is None
    assert gen.fill("=div(r.json:c?, 2):.2f", records, {}) == gen.MISSING
    with pytest.raises(KeyError):
        gen.derived("div(r.json:c, 2)", records, {})  # not optional: an error
    with pytest.raises(TypeError):
        gen.derived("div(r.json:b, 2)", records, {})  # a null, not optional

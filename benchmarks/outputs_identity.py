"""Are the project's outputs the same as a reference commit's? (issue 26: a redesign
that must not change a number).

Every case is run twice with this interpreter, once on the reference commit (checked
out into a temporary ``git worktree`` and put first on ``PYTHONPATH``) and once on
the working tree, each into its own folder; then every dataset of every HDF5 file
and every number (and string) of every ``summary.json`` are compared. Run times and
provenance are not (``provenance`` groups and objects, keys starting with ``wall``,
the command line, commit, versions and creation date; HDF5 attributes); the
physical times of the data are.

For each case the record holds the number of datasets and JSON values compared, the
largest absolute difference max |a - b| and the largest relative one
max |a - b| / max(|a|, |b|), whether every value is bit for bit the same (NaN
equal to NaN), the differing entries (largest first) and what is missing on either
side.

Cases: ``strip-demo`` (``solve strip --B 1e-7 --quick --ds-max 0.1``), ``strip-1e-11``
(``solve strip --B 1e-11``, about a minute), ``biot``, ``halfspace``, ``beam``
(``--quick``) and ``sample-a`` (``process`` of a copy of the bundled
``sulcus_lab/data/sample-a``).

Usage::

    python benchmarks/outputs_identity.py --ref main
    python benchmarks/outputs_identity.py --ref main --case biot --scatter biot
    python benchmarks/outputs_identity.py --ref-outputs /tmp/ref   # reuse a ref run

``--pin-eigen-start`` gives scipy's ``eigsh`` (ARPACK) a fixed start vector on both
sides through a ``sitecustomize`` module first on the path: its default start is
random, so the sign of a critical mode (the direction the beam buckles) and the last
digits of Biot's eigenvalues change from run to run of the same commit.
``--scatter CASE`` runs that case's reference twice and records the reference's own
run-to-run differences (a scene whose solver draws a random start, e.g. an
eigensolver, differs from itself at round-off: that is the scale to judge its
differences against). With ``--ref-outputs DIR`` the reference folders are taken
from DIR/<case> (made by an earlier run with ``--keep``, or by hand with the
commands above) instead of being computed. The record goes to
``benchmarks/results/outputs_identity.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from _record import RESULTS, ROOT, Run

SAMPLE = Path("sulcus_lab") / "data" / "sample-a"

#: case -> the CLI arguments (``{out}`` the output folder, ``{input}`` the case's
#: input copy)
CASES: dict[str, list[str]] = {
    "strip-demo": ["solve", "strip", "--B", "1e-7", "--quick", "--ds-max", "0.1",
                   "--no-restart", "--no-progress", "--out", "{out}"],
    "strip-1e-11": ["solve", "strip", "--B", "1e-11", "--no-restart",
                    "--no-progress", "--out", "{out}"],
    "biot": ["solve", "biot", "--quick", "--out", "{out}"],
    "halfspace": ["solve", "halfspace", "--quick", "--out", "{out}"],
    "beam": ["solve", "beam", "--quick", "--no-progress", "--out", "{out}"],
    "sample-a": ["process", "--no-progress", "--out", "{out}", "{input}"],
}  # fmt: skip

#: put first on PYTHONPATH by --pin-eigen-start: ARPACK's start vector, random when
#: not given (so the sign of an eigenvector and the last digits of the eigenvalues
#: change from run to run), becomes a fixed pseudo-random one of the problem's size
PIN_EIGEN_START = """\
import numpy as np
import scipy.sparse.linalg as _sla

_eigsh = _sla.eigsh


def eigsh(A, *args, **kw):
    if kw.get("v0") is None:
        kw["v0"] = np.random.default_rng(26).standard_normal(A.shape[0])
    return _eigsh(A, *args, **kw)


_sla.eigsh = eigsh
"""

#: JSON keys and HDF5 path components not compared (provenance and run times:
#: wall clocks, not the physical times of the data, which are compared)
SKIP_KEYS = ("provenance", "created_utc", "command", "argv", "cwd", "git_commit",
             "versions")  # fmt: skip


def _skipped(key: str) -> bool:
    """Whether a JSON key or HDF5 path component is provenance or a wall time."""
    k = key.lower()
    return k in SKIP_KEYS or k.startswith("wall")


# ---------------------------------------------------------------- running


def run_case(
    case: str, src: Path, dest: Path, log: Path, pin: Path | None = None
) -> float:
    """Run ``case`` with the sources at ``src`` into ``dest`` (``pin``: a folder with
    the ``sitecustomize.py`` of :data:`PIN_EIGEN_START`, first on the path); returns
    the wall time (s). Raises RuntimeError (with the log's tail) if it fails."""
    if dest.exists():
        shutil.rmtree(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    inp = dest.parent / f"{case}-input"
    if case == "sample-a":
        if inp.exists():
            shutil.rmtree(inp)
        shutil.copytree(ROOT / SAMPLE, inp)  # one input for both sides
    args = [a.format(out=dest, input=inp) for a in CASES[case]]
    cmd = [sys.executable, "-c", "from sulcus_lab.cli import main; main()", *args]
    path = str(src) if pin is None else f"{pin}{os.pathsep}{src}"
    env = dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg")
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.run(
            cmd, cwd=src, env=env, stdout=fh, stderr=subprocess.STDOUT
        )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = log.read_text()[-2000:]
        raise RuntimeError(f"{case} on {src} failed ({proc.returncode}):\n{tail}")
    return wall


def reference_tree(ref: str, where: Path) -> Path:
    """The reference commit checked out (detached) into a new worktree at ``where``."""
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where),
                    ref], check=True, capture_output=True)  # fmt: skip
    return where


def remove_tree(where: Path) -> None:
    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                    str(where)], check=False, capture_output=True)  # fmt: skip


# ---------------------------------------------------------------- comparing


class Diff:
    """The comparison of one case: counts, largest differences, the entries that
    differ and what is on one side only."""

    def __init__(self) -> None:
        self.n_values = 0  # numbers and strings compared (array entries counted)
        self.n_items = 0  # datasets and JSON leaves compared
        self.max_abs = 0.0
        self.max_rel = 0.0
        self.differing: list[dict[str, Any]] = []
        self.only_ref: list[str] = []
        self.only_new: list[str] = []

    def numbers(self, where: str, a: np.ndarray, b: np.ndarray) -> None:
        self.n_items += 1
        if a.shape != b.shape:
            self.differing.append({"where": where, "what": f"shape {a.shape} vs "
                                   f"{b.shape}"})  # fmt: skip
            return
        a = a.astype(float, copy=False).ravel()
        b = b.astype(float, copy=False).ravel()
        self.n_values += a.size
        both_nan = np.isnan(a) & np.isnan(b)
        same = (a == b) | both_nan
        if same.all():
            return
        with np.errstate(invalid="ignore"):
            d = np.where(same, 0.0, np.abs(a - b))
            d = np.where(np.isnan(d), np.inf, d)  # NaN on one side only
            scale = np.maximum(np.abs(a), np.abs(b))
            rel = np.where(d == 0, 0.0, d / np.where(scale > 0, scale, 1.0))
        rel = np.where(np.isnan(rel), np.inf, rel)
        i = int(np.argmax(d))
        self.max_abs = max(self.max_abs, float(d.max()))
        self.max_rel = max(self.max_rel, float(rel.max()))
        self.differing.append({"where": where, "n": int((~same).sum()),
                               "of": int(a.size), "max_abs": float(d.max()),
                               "max_rel": float(rel.max()), "at": i,
                               "ref": float(a[i]), "new": float(b[i])})  # fmt: skip

    def strings(self, where: str, a: Any, b: Any) -> None:
        self.n_items += 1
        self.n_values += 1
        if a != b:
            self.differing.append({"where": where, "ref": str(a)[:200],
                                   "new": str(b)[:200]})  # fmt: skip

    def record(self) -> dict[str, Any]:
        self.differing.sort(key=lambda e: -float(e.get("max_abs", math.inf)))
        return {
            "identical": not self.differing and not self.only_ref
            and not self.only_new,
            "items_compared": self.n_items,
            "values_compared": self.n_values,
            "max_abs_diff": self.max_abs,
            "max_rel_diff": self.max_rel,
            "n_differing_items": len(self.differing),
            "differing": self.differing[:40],
            "only_in_ref": self.only_ref[:40],
            "only_in_new": self.only_new[:40],
        }  # fmt: skip


def _datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset) and not any(
                _skipped(part) for part in name.split("/")
            ):
                out[name] = obj[()]

        f.visititems(visit)
    return out


def _is_numeric(v: Any) -> bool:
    return isinstance(v, np.ndarray) and v.dtype.kind in "biuf"


def compare_h5(diff: Diff, rel: str, ref: Path, new: Path) -> None:
    a, b = _datasets(ref), _datasets(new)
    diff.only_ref += [f"{rel}:{k}" for k in sorted(a.keys() - b.keys())]
    diff.only_new += [f"{rel}:{k}" for k in sorted(b.keys() - a.keys())]
    for k in sorted(a.keys() & b.keys()):
        va, vb = np.asarray(a[k]), np.asarray(b[k])
        where = f"{rel}:{k}"
        if va.dtype.names and va.dtype == vb.dtype:
            for name in va.dtype.names:
                fa, fb = np.asarray(va[name]), np.asarray(vb[name])
                if _is_numeric(fa) and _is_numeric(fb):
                    diff.numbers(f"{where}.{name}", fa, fb)
                else:
                    diff.strings(f"{where}.{name}", fa.tolist(), fb.tolist())
        elif _is_numeric(va) and _is_numeric(vb):
            diff.numbers(where, va, vb)
        else:
            diff.strings(where, va.tolist(), vb.tolist())


def _leaves(obj: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(path, value) of every JSON leaf outside the skipped keys."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not _skipped(str(k)):
                yield from _leaves(v, f"{path}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, obj


def compare_json(diff: Diff, rel: str, ref: Path, new: Path, roots) -> None:
    """Every number and string of two JSON files (the run folders in strings
    replaced by one placeholder: the two sides write to different folders)."""
    a = dict(_leaves(json.loads(ref.read_text())))
    b = dict(_leaves(json.loads(new.read_text())))
    diff.only_ref += [f"{rel}:{k}" for k in sorted(a.keys() - b.keys())]
    diff.only_new += [f"{rel}:{k}" for k in sorted(b.keys() - a.keys())]
    for k in sorted(a.keys() & b.keys()):
        va, vb = a[k], b[k]
        num = (int, float)
        if (
            isinstance(va, num)
            and isinstance(vb, num)
            and not (isinstance(va, bool) or isinstance(vb, bool))
        ):
            diff.numbers(f"{rel}:{k}", np.array([va]), np.array([vb]))
        else:
            if isinstance(va, str) and isinstance(vb, str):
                va, vb = (
                    va.replace(str(roots[0]), "<run>"),
                    vb.replace(str(roots[1]), "<run>"),
                )
            diff.strings(f"{rel}:{k}", va, vb)


def compare_outputs(ref: Path, new: Path) -> dict[str, Any]:
    """The comparison of two output folders: their HDF5 files and summary.json."""
    diff = Diff()
    files = {}
    for side, root in (("ref", ref), ("new", new)):
        files[side] = {
            p.relative_to(root).as_posix()
            for p in root.rglob("*")
            if p.suffix == ".h5" or p.name == "summary.json"
        }
    diff.only_ref += sorted(files["ref"] - files["new"])
    diff.only_new += sorted(files["new"] - files["ref"])
    common = sorted(files["ref"] & files["new"])
    for rel in common:
        if rel.endswith(".h5"):
            compare_h5(diff, rel, ref / rel, new / rel)
        else:
            compare_json(diff, rel, ref / rel, new / rel, (ref, new))
    out = diff.record()
    out["files"] = common
    return out


def _scatter(res: dict[str, Any]) -> dict[str, Any]:
    """The summary of a reference-against-itself comparison."""
    keys = ("identical", "max_abs_diff", "max_rel_diff", "n_differing_items")
    return {k: res[k] for k in keys} | {"differing": res["differing"][:10]}


# ---------------------------------------------------------------- main


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", default="main", help="reference commit (default main)")
    ap.add_argument("--ref-outputs", type=Path, default=None,
                    help="take the reference outputs from DIR/<case> instead of "
                    "running the reference commit")  # fmt: skip
    ap.add_argument("--case", action="append", choices=sorted(CASES),
                    help="a case to run (repeat; default all)")  # fmt: skip
    ap.add_argument(
        "--work",
        type=Path,
        default=None,
        help="folder for the outputs (default: a temporary one)",
    )
    ap.add_argument("--keep", action="store_true", help="keep the --work folder")
    ap.add_argument("--scatter", action="append", choices=sorted(CASES), default=[],
                    help="also run the reference of this case a second time and "
                    "record its own run-to-run differences (repeat)")  # fmt: skip
    ap.add_argument("--pin-eigen-start", action="store_true",
                    help="give ARPACK (scipy eigsh) a fixed start vector on both "
                    "sides (its default start is random)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=RESULTS / "outputs_identity.json")
    return ap


def one_case(case: str, args, work: Path, ref_src: Path | None, pin) -> dict:
    """Run one case on both sides (the reference from ``ref_src`` or
    ``--ref-outputs``) and compare; with ``--scatter`` the reference twice."""
    if ref_src is not None:
        ref_out = work / "ref" / case
        t_ref = run_case(case, ref_src, ref_out, work / f"ref-{case}.log", pin)
    else:
        ref_out, t_ref = args.ref_outputs / case, None
    new_out = work / "new" / case
    t_new = run_case(case, ROOT, new_out, work / f"new-{case}.log", pin)
    res = compare_outputs(ref_out, new_out)
    res.update(command=CASES[case], wall_s_ref=t_ref, wall_s_new=t_new)
    if case in args.scatter and ref_src is not None:
        again = work / "ref-again" / case
        run_case(case, ref_src, again, work / f"ref-again-{case}.log", pin)
        res["reference_scatter"] = _scatter(compare_outputs(ref_out, again))
    print(f"{case:12s} identical={res['identical']!s:5s} "
          f"values={res['values_compared']:>9d} "
          f"max_abs={res['max_abs_diff']:.3g} max_rel={res['max_rel_diff']:.3g}"
          f" differing={res['n_differing_items']}", flush=True)  # fmt: skip
    return res


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    run = Run.start(__file__, argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="outputs-identity-"))
    work.mkdir(parents=True, exist_ok=True)
    ref_src = ref_commit = None
    if args.ref_outputs is None:
        ref_src = reference_tree(args.ref, work / "ref-src")
        ref_commit = subprocess.run(["git", "-C", str(ref_src), "rev-parse", "HEAD"],
                                    capture_output=True, text=True,
                                    check=True).stdout.strip()  # fmt: skip
    pin = None
    if args.pin_eigen_start:
        pin = work / "pin"
        pin.mkdir(exist_ok=True)
        (pin / "sitecustomize.py").write_text(PIN_EIGEN_START)
    try:
        results = {c: one_case(c, args, work, ref_src, pin) for c in args.case or CASES}
    finally:
        if ref_src is not None:
            remove_tree(ref_src)
        if not args.keep and args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    record = {
        "benchmark": "outputs_identity",
        "reference": args.ref if args.ref_outputs is None else str(args.ref_outputs),
        "reference_commit": ref_commit,
        "eigen_start_pinned": bool(args.pin_eigen_start),
        "cases": results,
        "all_identical": all(r["identical"] for r in results.values()),
        "max_abs_diff": max((r["max_abs_diff"] for r in results.values()), default=0.0),
        "max_rel_diff": max((r["max_rel_diff"] for r in results.values()), default=0.0),
    }  # fmt: skip
    run.write_json(args.out, record)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

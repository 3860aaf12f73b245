"""Independent jobs in parallel processes (many experiment folders, many twins, a sweep
of B): each job writes its own outputs atomically, so a crash loses only that job."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

from sulcus_lab.errors import PipelineInputError


@dataclass(frozen=True)
class JobOutcome:
    """What one job returned, or the error that stopped it (as text)."""

    item: Any
    result: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def run_jobs(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    jobs: int = 1,
    desc: str = "jobs",
    progress: bool = True,
) -> list[JobOutcome]:
    """Call ``fn(item)`` for every item, in ``jobs`` worker processes (``jobs = 1``:
    in this process), in the order given. A job that raises is reported in its
    outcome and does not stop the others. ``fn`` must be picklable (a module-level
    function) when ``jobs > 1``."""
    if jobs < 1:
        raise PipelineInputError(f"--jobs {jobs}: expected a positive number of jobs")
    outcomes: dict[int, JobOutcome] = {}
    bar = tqdm(total=len(items), desc=desc, disable=not progress or len(items) < 2)
    if jobs == 1 or len(items) < 2:
        for k, item in enumerate(items):
            try:
                outcomes[k] = JobOutcome(item, fn(item))
            except Exception as exc:  # one failed job must not stop the others
                outcomes[k] = JobOutcome(item, error=f"{type(exc).__name__}: {exc}")
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
            for fut in as_completed(futures):
                k = futures[fut]
                try:
                    outcomes[k] = JobOutcome(items[k], fut.result())
                except Exception as exc:
                    outcomes[k] = JobOutcome(
                        items[k], error=f"{type(exc).__name__}: {exc}"
                    )
                bar.update()
    bar.close()
    return [outcomes[k] for k in range(len(items))]

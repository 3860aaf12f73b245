"""Independent jobs (a sweep of B, experiment folders, twins) through one
:class:`concurrent.futures.Executor`.

Backends, chosen by :class:`ExecutorSpec` (the ``-j/--jobs``, ``--scheduler`` and
``--cluster`` options of the commands):

- in this process (``--jobs 1``, the default: tracebacks and debuggers work);
- a local process pool (``--jobs N``); a worker that dies (killed, out of memory)
  breaks a :class:`~concurrent.futures.ProcessPoolExecutor` whole, so the pool is
  replaced and the jobs it was running are tried again, up to ``MAX_ATTEMPTS``;
- Dask distributed: an existing scheduler (``--scheduler tcp://host:8786``) or a SLURM
  cluster made by dask-jobqueue (``--cluster slurm``, options from
  :func:`slurm_options`). Dask re-runs the tasks of a dead worker itself
  (``distributed.scheduler.allowed-failures``) and then reports ``KilledWorker``.

Dask is an optional extra (``pip install -e ".[cluster]"``) imported only inside the
functions here. :func:`run_jobs` yields one :class:`JobOutcome` per parameter set as
the jobs finish; a job that raises is reported in its outcome and does not stop the
others. Each job writes its own outputs; only the caller (the driver) writes indexes.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import threading
import tomllib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sulcus_lab.errors import PipelineInputError

#: tries of a job whose local worker process died (the dask backends use dask's own
#: ``distributed.scheduler.allowed-failures``)
MAX_ATTEMPTS = 3
#: environment variable naming the ``--cluster`` configuration file
CONFIG_ENV = "SULCUS_LAB_CLUSTER_CONFIG"
CLUSTERS = ("slurm",)
_INSTALL = 'pip install -e ".[cluster]"'


@dataclass(frozen=True)
class ExecutorSpec:
    """Where jobs run: ``jobs`` local processes (1: this process), or a Dask
    ``scheduler`` address, or a ``cluster`` made here (``"slurm"``) from
    ``cluster_config`` (a TOML file; see :func:`slurm_options`)."""

    jobs: int | None = None
    scheduler: str | None = None
    cluster: str | None = None
    cluster_config: Path | None = None

    def __post_init__(self) -> None:
        if self.jobs is not None and self.jobs < 1:
            raise PipelineInputError(
                f"--jobs {self.jobs}: expected a positive number of jobs"
            )
        if self.scheduler and self.cluster:
            raise PipelineInputError(
                f"--scheduler {self.scheduler} and --cluster {self.cluster}: give one "
                "(an existing cluster, or one to create)"
            )
        if self.cluster is not None and self.cluster not in CLUSTERS:
            raise PipelineInputError(
                f"--cluster {self.cluster!r}: expected one of {', '.join(CLUSTERS)}"
            )
        if self.scheduler and self.jobs is not None:
            raise PipelineInputError(
                f"--jobs {self.jobs} with --scheduler: the cluster's workers set the "
                "parallelism; leave --jobs out"
            )
        if self.cluster_config is not None and not self.cluster:
            raise PipelineInputError(
                f"--cluster-config {self.cluster_config}: only used with --cluster"
            )

    @property
    def uses_dask(self) -> bool:
        return bool(self.scheduler or self.cluster)


@dataclass(frozen=True)
class JobOutcome:
    """What job ``index`` (of the parameter list) returned, or the error that stopped
    it (as text: exception type and message)."""

    index: int
    params: Any
    result: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


# ------------------------------------------------------------------- options


def add_executor_arguments(parser: Any, what: str = "jobs") -> None:
    """The ``-j/--jobs``, ``--scheduler``, ``--cluster``, ``--cluster-config``
    options (see :func:`spec_from_args`)."""
    parser.add_argument(
        "-j",
        "--jobs",
        type=int,
        default=None,
        help=f"{what} run in parallel local processes (default 1: in this process); "
        "with --cluster slurm: the number of Dask workers to request",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help=f"run the {what} on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 "
        f"(needs {_INSTALL})",
    )
    parser.add_argument(
        "--cluster",
        choices=CLUSTERS,
        default=None,
        help=f"create a Dask cluster for the {what} (slurm: dask-jobqueue; see "
        "docs/cluster.md)",
    )
    parser.add_argument(
        "--cluster-config",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"TOML options of --cluster (default: ${CONFIG_ENV}, then dask-jobqueue's "
        "own configuration)",
    )


def spec_from_args(args: Any) -> ExecutorSpec:
    """An :class:`ExecutorSpec` from parsed :func:`add_executor_arguments` options."""
    return ExecutorSpec(
        jobs=args.jobs,
        scheduler=args.scheduler,
        cluster=args.cluster,
        cluster_config=args.cluster_config,
    )


def slurm_options(path: Path | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Keyword arguments of ``dask_jobqueue.SLURMCluster`` and of its scaling, from a
    TOML file (``path``, else ``$SULCUS_LAB_CLUSTER_CONFIG``, else none)::

        [slurm]            # any SLURMCluster argument; unset ones come from
        queue = "short"    # dask-jobqueue's config (~/.config/dask/jobqueue.yaml,
        cores = 4          # DASK_JOBQUEUE__SLURM__* environment variables)
        memory = "16GB"
        walltime = "02:00:00"
        [scale]
        jobs = 4           # or: minimum_jobs / maximum_jobs for adaptive scaling

    Returns ``(cluster_kwargs, scale_kwargs)``.
    """
    if path is None and os.environ.get(CONFIG_ENV):
        path = Path(os.environ[CONFIG_ENV])
    if path is None:
        return {}, {}
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise PipelineInputError(
            f"--cluster-config {path}: cannot read it as TOML ({exc})"
        ) from exc
    unknown = sorted(set(doc) - {"slurm", "scale"})
    if unknown:
        raise PipelineInputError(
            f"--cluster-config {path}: unknown table(s) {unknown}; expected [slurm] "
            "and [scale]"
        )
    scale = dict(doc.get("scale", {}))
    bad = sorted(set(scale) - {"jobs", "n", "minimum_jobs", "maximum_jobs"})
    if bad:
        raise PipelineInputError(
            f"--cluster-config {path}: [scale] has {bad}; expected jobs, n, "
            "minimum_jobs or maximum_jobs"
        )
    return dict(doc.get("slurm", {})), scale


# ------------------------------------------------------------------- backends


class InProcessExecutor(Executor):
    """Runs each submitted call at once, in this process (``--jobs 1``)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # reported through the future, like a pool's
            fut.set_exception(exc)
        return fut


class RestartingProcessPool(Executor):
    """A :class:`ProcessPoolExecutor` that survives the death of a worker: the broken
    pool is replaced and each call it was running is tried again (at most
    ``max_attempts`` tries in all, then its future holds the ``BrokenProcessPool``).
    """

    def __init__(self, max_workers: int, max_attempts: int = MAX_ATTEMPTS) -> None:
        self._max_workers = max_workers
        self._max_attempts = max_attempts
        self._lock = threading.Lock()
        self._pool = ProcessPoolExecutor(max_workers=max_workers)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        outer: Future = Future()
        self._launch(outer, fn, args, kwargs, 1)
        return outer

    def _launch(self, outer: Future, fn, args, kwargs, attempt: int) -> None:
        """Run the call on the current pool; settle ``outer`` when it ends."""
        with self._lock:
            pool = self._pool
        try:
            inner = pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            self._replace(pool)
            self._launch(outer, fn, args, kwargs, attempt)
            return

        def settle(done: Future) -> None:
            if outer.cancelled():
                return
            exc = done.exception()
            if isinstance(exc, BrokenProcessPool) and attempt < self._max_attempts:
                self._replace(pool)
                self._launch(outer, fn, args, kwargs, attempt + 1)
            elif exc is not None:
                outer.set_exception(exc)
            else:
                outer.set_result(done.result())

        inner.add_done_callback(settle)

    def _replace(self, broken: ProcessPoolExecutor) -> None:
        """A fresh pool instead of ``broken`` (once, whichever call notices first)."""
        with self._lock:
            if self._pool is broken:
                broken.shutdown(wait=False, cancel_futures=False)
                self._pool = ProcessPoolExecutor(max_workers=self._max_workers)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            pool = self._pool
        pool.shutdown(wait=wait, cancel_futures=cancel_futures)


@dataclass
class Backend:
    """An open executor, a name for messages and how many jobs it runs at once."""

    executor: Executor
    name: str
    slots: Callable[[], int]


def _import_distributed(option: str):
    """``distributed``, or the one-line error saying how to install it."""
    try:
        import distributed  # optional: the [dask] extra
    except ImportError as exc:
        raise PipelineInputError(
            f"{option} needs dask.distributed, which is not installed: {_INSTALL}"
        ) from exc
    return distributed


def _dask_backend(client: Any, name: str) -> Backend:
    """A Dask client's executor; its slots are the cluster's worker threads now."""

    def slots() -> int:
        return max(1, sum(client.nthreads().values()))

    return Backend(client.get_executor(pure=False), name, slots)


@contextlib.contextmanager
def _scheduler_backend(address: str) -> Iterator[Backend]:
    """A client of the running scheduler at ``address``."""
    distributed = _import_distributed("--scheduler")
    try:
        # waits distributed.comm.timeouts.connect (dask config, 30 s by default)
        client = distributed.Client(address)
    except (OSError, TimeoutError, ValueError) as exc:
        raise PipelineInputError(
            f"--scheduler {address}: cannot connect ({exc}); expected the address of "
            "a running Dask scheduler, e.g. tcp://10.0.0.5:8786"
        ) from exc
    try:
        yield _dask_backend(client, f"dask scheduler {address}")
    finally:
        client.close()


@contextlib.contextmanager
def _slurm_backend(spec: ExecutorSpec) -> Iterator[Backend]:
    """A SLURMCluster scaled as configured, and a client of it; both closed after."""
    distributed = _import_distributed("--cluster slurm")
    try:
        from dask_jobqueue import SLURMCluster  # optional: the [dask] extra
    except ImportError as exc:
        raise PipelineInputError(
            f"--cluster slurm needs dask-jobqueue, which is not installed: {_INSTALL}"
        ) from exc
    kwargs, scale = slurm_options(spec.cluster_config)
    if shutil.which("sbatch") is None:
        # dask-jobqueue would log the failed submissions and wait for workers forever
        raise PipelineInputError(
            "--cluster slurm: sbatch is not on PATH; run on a SLURM login node, or "
            "start Dask workers yourself and give --scheduler ADDRESS"
        )
    if spec.jobs is not None:
        scale = {"n": spec.jobs}
    try:
        cluster = SLURMCluster(**kwargs)
    except (TypeError, ValueError) as exc:
        raise PipelineInputError(
            f"--cluster slurm: bad SLURMCluster options {sorted(kwargs)} ({exc})"
        ) from exc
    try:
        if "minimum_jobs" in scale or "maximum_jobs" in scale:
            cluster.adapt(**scale)
        else:
            cluster.scale(**(scale or {"jobs": 1}))
        client = distributed.Client(cluster)
        try:
            yield _dask_backend(client, "dask SLURM cluster")
        finally:
            client.close()
    finally:
        cluster.close()


@contextlib.contextmanager
def open_backend(spec: ExecutorSpec) -> Iterator[Backend]:
    """The executor that ``spec`` names, shut down (and a created cluster closed)
    when the block ends."""
    if spec.scheduler:
        with _scheduler_backend(spec.scheduler) as backend:
            yield backend
        return
    if spec.cluster:
        with _slurm_backend(spec) as backend:
            yield backend
        return
    n = spec.jobs or 1
    ex: Executor = InProcessExecutor() if n == 1 else RestartingProcessPool(n)
    with ex:
        yield Backend(ex, "this process" if n == 1 else f"{n} processes", lambda: n)


# ------------------------------------------------------------------- running


def _error_text(exc: BaseException) -> str:
    """``Type: message`` of a job's exception."""
    return f"{type(exc).__name__}: {exc}"


def _bar(total: int, desc: str, progress: bool) -> tqdm:
    """One bar over jobs, to stderr, drawn only on a terminal."""
    shown = progress and total > 0 and sys.stderr.isatty()
    return tqdm(total=total, desc=desc, disable=not shown, file=sys.stderr)


def run_jobs(
    fn: Callable[[Any], Any],
    params: Sequence[Any],
    spec: ExecutorSpec | None = None,
    *,
    desc: str = "jobs",
    progress: bool = True,
) -> Iterator[JobOutcome]:
    """Call ``fn(p)`` for every parameter set ``p`` on the backend of ``spec`` and
    yield a :class:`JobOutcome` for each as it finishes (any order; ``index`` says
    which). ``fn`` and ``p`` must be picklable for a pool or Dask (a module-level
    function). Jobs are handed out as slots free up, so "running" on the bar is
    what runs."""
    spec = spec or ExecutorSpec()
    items = list(params)
    with open_backend(spec) as backend:
        yield from _drain(backend, fn, items, _bar(len(items), desc, progress))


def _drain(
    backend: Backend, fn: Callable[[Any], Any], items: list[Any], bar: tqdm
) -> Iterator[JobOutcome]:
    """Submit while slots are free, yield outcomes as futures finish."""
    waiting = list(range(len(items)))[::-1]
    running: dict[Future, int] = {}
    n_done = n_failed = 0
    try:
        while waiting or running:
            while waiting and len(running) < backend.slots():
                k = waiting.pop()
                running[backend.executor.submit(fn, items[k])] = k
            bar.set_postfix(done=n_done, failed=n_failed, running=len(running))
            finished, _ = wait(running, timeout=5.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                k = running.pop(fut)
                exc = fut.exception()
                if exc is None:
                    n_done += 1
                    outcome = JobOutcome(k, items[k], fut.result())
                else:
                    n_failed += 1
                    outcome = JobOutcome(k, items[k], error=_error_text(exc))
                bar.update()
                yield outcome
        bar.set_postfix(done=n_done, failed=n_failed, running=0)
    finally:
        for fut in running:
            fut.cancel()
        bar.close()

"""Running a campaign on Dask: an embedded LocalCluster or a real scheduler.

:func:`run_campaign` opens the output directory (:class:`~.store.ResultStore`),
finds the runs not yet stored, submits them in batches (several runs per task so
that the scheduler's per-task cost stays a small fraction of the work), and stores
each batch as a part file the moment its result arrives. Killing the command
therefore loses at most the batches in flight; the same command later runs only
the missing indices. A worker that dies mid-task has its tasks rescheduled on the
others by Dask (a LocalCluster's nanny also restarts it); the rows do not depend
on where or how often a run was computed.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nutation_sim.campaign.errors import CampaignError
from nutation_sim.campaign.report import write_report
from nutation_sim.campaign.runner import run_batch
from nutation_sim.campaign.spec import CampaignSpec
from nutation_sim.campaign.store import ResultStore
from nutation_sim.campaign.summary import summarize

__all__ = ["ENGINES", "CampaignResult", "open_client", "plan_batches", "run_campaign"]

#: ``batch`` (many runs per array operation, campaign.batched) or ``scalar`` (one
#: run at a time, campaign.runner: the reference).
ENGINES: tuple[str, ...] = ("batch", "scalar")
#: Upper bound of runs per task of the scalar engine (a task of 20 s runs then
#: takes seconds, not minutes).
MAX_BATCH = 50
#: Upper bound of runs per task of the batch engine: one array integration
#: (campaign.batched.ARRAY_CHUNK).
MAX_ARRAY_BATCH = 1024
#: Tasks per worker aimed at, so that the last tasks do not leave workers idle.
TASKS_PER_WORKER = 8
CONNECT_TIMEOUT = 5.0  # [s] to reach a scheduler
WORKER_TIMEOUT = 120.0  # [s] for a scheduler to have at least one worker
#: Dask settings for the embedded cluster: no statistical profiler sampling the
#: worker's stacks every 10 ms (it costs CPU and nobody reads it here).
WORKER_CONFIG: dict[str, Any] = {"distributed.worker.profile.enabled": False}
_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|inproc|ucx)://[^\s/]+(:\d+)?/?$")


@dataclass(frozen=True)
class CampaignResult:
    """What one command did: ``runs`` requested, ``stored_before`` found on disk,
    ``computed`` now, ``workers`` used, ``elapsed`` wall time of the computation
    [s] (cluster start excluded), ``out`` the directory, ``summary`` what
    summary.json holds."""

    runs: int
    stored_before: int
    computed: int
    workers: int
    elapsed: float
    out: Path
    summary: dict[str, Any]


def plan_batches(
    indices: Sequence[int], workers: int, batch_size: int | None, largest: int = MAX_BATCH
) -> list[list[int]]:
    """Split ``indices`` into tasks: ``batch_size`` runs each, or (None) enough
    for about :data:`TASKS_PER_WORKER` tasks per worker, at most ``largest``."""
    if not indices:
        return []
    if batch_size is None:
        per = math.ceil(len(indices) / (max(workers, 1) * TASKS_PER_WORKER))
        batch_size = max(1, min(largest, per))
    return [list(indices[i : i + batch_size]) for i in range(0, len(indices), batch_size)]


@contextlib.contextmanager
def open_client(workers: int, scheduler: str | None = None) -> Iterator[Any]:
    """A dask.distributed Client: connected to ``scheduler`` (``tcp://HOST:PORT``),
    or to an embedded LocalCluster of ``workers`` single-threaded processes.

    Raises:
        CampaignError: the scheduler cannot be reached or has no worker.
    """
    dd: Any = importlib.import_module("dask.distributed")  # untyped: used as Any
    Client, LocalCluster = dd.Client, dd.LocalCluster
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    cluster = None
    if scheduler is not None:
        if not _ADDRESS.match(scheduler):
            raise CampaignError(f"--scheduler {scheduler!r}: expected an address tcp://HOST:PORT")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            detail = " ".join(str(exc).split())
            raise CampaignError(f"cannot reach the Dask scheduler {scheduler} ({detail})") from None
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise CampaignError(
                f"the Dask scheduler {scheduler} has no worker ({' '.join(str(exc).split())})"
            ) from None
    else:
        if workers < 1:
            raise CampaignError(f"--workers must be at least 1, got {workers}")
        importlib.import_module("dask").config.set(WORKER_CONFIG)
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        )
        client = Client(cluster)
    try:
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)


def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="run",
        desc="montecarlo",
        file=sys.stderr,
        disable=not enabled,
        dynamic_ncols=True,
        smoothing=0.05,
    )


def _compute(
    client: Any,
    spec: CampaignSpec,
    store: ResultStore,
    batches: list[list[int]],
    on_rows: Callable[[int], None],
    engine: str = "batch",
) -> None:
    """Submit the batches and store each result as it arrives."""
    as_completed: Any = importlib.import_module("dask.distributed").as_completed
    spec_future = client.scatter(spec, broadcast=True, hash=False)
    tag = spec.fingerprint()[:12]
    task = _task(engine)
    futures = [
        client.submit(task, spec_future, batch, key=f"nutation-campaign-{tag}-{engine}-{batch[0]}")
        for batch in batches
    ]
    try:
        for future in as_completed(futures):
            try:
                rows = future.result()
            except Exception as exc:  # a task that failed on every worker it ran on
                detail = " ".join(str(exc).split()) or type(exc).__name__
                raise CampaignError(f"a campaign task failed: {detail}") from None
            store.write(rows)
            future.release()
            on_rows(len(rows))
            store.maybe_compact()
    finally:
        for future in futures:
            future.cancel()


def _task(engine: str) -> Callable[[CampaignSpec, Sequence[int]], list[dict[str, Any]]]:
    """The Dask task function of ``engine``."""
    if engine == "scalar":
        return run_batch
    if engine == "batch":
        from nutation_sim.campaign.batched import run_batch_array

        return run_batch_array
    raise CampaignError(f"--engine must be one of {', '.join(ENGINES)}, got {engine!r}")


def run_campaign(
    spec: CampaignSpec,
    out: Path | str,
    *,
    runs: int | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = False,
    client: Any = None,
    engine: str = "batch",
) -> CampaignResult:
    """Compute the missing runs of ``spec`` (0..runs-1) into ``out``.

    Args:
        spec: the campaign; ``runs`` overrides its number of runs.
        workers: processes of the embedded LocalCluster (ignored with a scheduler
            or a client).
        scheduler: address of a running Dask scheduler.
        progress: show a progress bar with ETA on stderr.
        client: an already connected dask Client to use instead.
        engine: ``'batch'`` (runs integrated and fitted together) or ``'scalar'``
            (one run at a time, the reference); the rows are the same.
    """
    _task(engine)
    total = spec.runs if runs is None else runs
    if total < 1:
        raise CampaignError(f"--runs must be at least 1, got {total}")
    with ResultStore(out, spec) as store:
        done = store.completed()
        missing = [i for i in range(total) if i not in done]
        before = total - len(missing)
        elapsed = 0.0
        used = workers
        if missing:
            with contextlib.ExitStack() as stack:
                if client is None:
                    client = stack.enter_context(open_client(workers, scheduler))
                used = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
                largest = MAX_ARRAY_BATCH if engine == "batch" else MAX_BATCH
                batches = plan_batches(missing, used, spec.batch_size, largest)
                bar = stack.enter_context(_progress(total, before, progress))
                start = time.monotonic()
                _compute(client, spec, store, batches, bar.update, engine)
                elapsed = time.monotonic() - start
        table = store.finalise(total)
        summary = summarize(table, spec, total)
        summary["command"] = {
            "stored_before": before,
            "computed": len(missing),
            "workers": used,
            "elapsed": elapsed,
            "engine": engine,
        }
        summary["output"] = {
            "results": str(store.dataset),
            "summary": str(store.out / "summary.json"),
            "report": str(write_report(table, spec, summary, store.out)),
        }
        tmp = store.out / ".summary.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        os.replace(tmp, store.out / "summary.json")
    return CampaignResult(total, before, len(missing), used, elapsed, Path(out), summary)

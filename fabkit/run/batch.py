"""Batches: many jobs run in parallel on local processes or on a Dask cluster.

A batch never stops at the first failure: every job runs, each gets its own
output folder ``OUT/<job name>/`` (written atomically by :mod:`fabkit.run.pipeline`), and
``OUT/batch.json`` lists per job whether it succeeded, its error message and
its wall time. A failed job leaves no folder behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fabkit._util.fileio import atomic_write
from fabkit.errors import FabkitError, InvalidInput
from fabkit.run.jobs import Job

__all__ = ["BatchResult", "run_batch", "run_one"]


class JobTimeout(BaseException):  # not swallowed by a stage's `except Exception`
    """A job ran past its time (raised in the worker by the alarm)."""


def _on_alarm(signum: int, frame: Any) -> None:
    from fabkit._util.stop import request_stop
    request_stop()  # compiled kernels return; the alarm's exception unwinds the rest
    raise JobTimeout


def run_one(job_json: str, out_dir: str, timeout: float | None = None) -> dict[str, Any]:
    """Run one job given as JSON; never raises (the outcome is in the dict).

    Importable at module level so process pools and Dask workers can call it.
    ``timeout`` (seconds) ends the job with an error (its output folder stays as it
    was) where this runs in a process's main thread (local workers); on Dask the
    client stops waiting instead (:func:`run_batch`).
    """
    from fabkit._util.stop import clear_stop
    from fabkit.run.pipeline import run_job
    t0 = time.perf_counter()
    armed = (timeout is not None and threading.current_thread() is threading.main_thread())
    old = None
    if armed:
        clear_stop()
        old = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, float(timeout))  # type: ignore[arg-type]
    try:
        job = Job.model_validate_json(job_json)
        report = run_job(job, Path(out_dir))
        return {"name": job.name, "ok": True, "error": None, "out": out_dir,
                "seconds": time.perf_counter() - t0,
                "files": len(report.get("files", []))}
    except JobTimeout:
        return _timed_out(job_json, timeout, time.perf_counter() - t0)
    except FabkitError as exc:
        return {"name": _name(job_json), "ok": False, "error": " ".join(str(exc).split()),
                "kind": type(exc).__name__, "out": None, "seconds": time.perf_counter() - t0}
    except Exception as exc:  # an internal error in one job must not sink the batch
        if armed and isinstance(exc.__context__, JobTimeout):
            return _timed_out(job_json, timeout, time.perf_counter() - t0)
        return {"name": _name(job_json), "ok": False,
                "error": f"internal error: {type(exc).__name__}: {str(exc)[:300]}",
                "kind": "internal", "out": None, "seconds": time.perf_counter() - t0}
    finally:
        if armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
            clear_stop()


def _timed_out(job_json: str, timeout: float | None, seconds: float) -> dict[str, Any]:
    return {"name": _name(job_json), "ok": False,
            "error": f"timed out after {timeout:g} s (--job-timeout); its output folder was "
                     "left as it was", "kind": "timeout", "out": None, "seconds": seconds}


def _worker_init(parent: int | None = None) -> None:
    """In each local worker: SIGTERM unwinds the job (its staging is removed), and the
    worker ends when its parent does — PR_SET_PDEATHSIG on Linux, and a thread that
    notices the parent's pid change elsewhere (a worker busy with a long job never reads
    the pool's queue, so the closed queue alone does not end it)."""
    from fabkit.run import signals
    signals.install(watchdog=True)
    if parent is None:
        parent = os.getppid()
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while True:
            if os.getppid() != parent:  # also a parent gone before prctl was called
                os.kill(os.getpid(), signal.SIGTERM)
                return
            time.sleep(0.5)

    threading.Thread(target=watch, name="fabkit-parent-watch", daemon=True).start()


def _name(job_json: str) -> str:
    try:
        return str(json.loads(job_json).get("name", "?"))
    except ValueError:
        return "?"


@dataclass(frozen=True)
class BatchResult:
    """Outcome of :func:`run_batch`: one dict per job, in job order."""

    results: list[dict[str, Any]]
    seconds: float
    workers: int
    scheduler: str | None

    @property
    def ok(self) -> bool:
        return all(r["ok"] for r in self.results)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.results if not r["ok"]]


def run_batch(jobs: Sequence[Job], out: str | os.PathLike[str], workers: int = 2,
              scheduler: str | None = None,
              progress: Callable[[dict[str, Any]], None] | None = None,
              job_timeout: float | None = None,
              connect_timeout: float = 10.0) -> BatchResult:
    """Run jobs in parallel; each writes ``out/<name>/``; ``out/batch.json`` summarises.

    Parameters
    ----------
    jobs : sequence of Job
    out : path
        Batch output folder (created).
    workers : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:port``); the jobs are
        submitted there instead of to local processes.
    progress : callable, optional
        Called with each job's result dict as it finishes.
    job_timeout : float, optional
        Seconds one job may run; past it the job fails with ``kind == "timeout"`` and
        the others go on (local workers stop the job; on Dask the client stops waiting
        for it and cancels it).
    connect_timeout : float
        Seconds to wait for the Dask scheduler to answer (a server that accepts the
        connection and never answers is refused after this).
    """
    if not jobs:
        raise InvalidInput("a batch needs at least one job")
    if workers < 1:
        raise InvalidInput(f"workers must be >= 1, got {workers}")
    if job_timeout is not None and not (math.isfinite(job_timeout) and job_timeout > 0):
        raise InvalidInput(f"job timeout must be > 0 seconds, got {job_timeout!r}")
    root = Path(out)
    if not root.parent.exists():
        raise InvalidInput(f"cannot create batch folder {str(root)!r}: its parent does not exist")
    from fabkit._util.supervise import notify
    notify("R" if os.path.lexists(root) else "C", root)  # an interrupted first batch leaves none
    root.mkdir(parents=True, exist_ok=True)
    payload = [(j.model_dump_json(), str(root / j.name)) for j in jobs]
    t0 = time.perf_counter()
    results: list[dict[str, Any]]
    if scheduler is not None:
        results = _dask(payload, scheduler, progress, job_timeout, connect_timeout)
    elif workers == 1 or len(jobs) == 1:
        results = []
        for args in payload:
            r = run_one(*args, timeout=job_timeout)
            results.append(r)
            if progress:
                progress(r)
    else:
        for _, folder in payload:  # a killed worker's folder is recovered by the supervisor
            notify("R" if os.path.lexists(folder) else "C", folder)
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                                 initializer=_worker_init, initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(run_one, *args, timeout=job_timeout) for args in payload]
            results = []
            for f in futures:
                r = f.result()
                results.append(r)
                if progress:
                    progress(r)
    res = BatchResult(results, time.perf_counter() - t0, workers, scheduler)
    summary = {"jobs": len(results), "succeeded": sum(r["ok"] for r in results),
               "failed": [{"name": r["name"], "error": r["error"]} for r in res.failed],
               "results": [{k: v for k, v in r.items() if k != "seconds"} for r in results]}
    with atomic_write(root / "batch.json") as fh:
        fh.write(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    from fabkit.run.report import write_index
    write_index(summary["results"], root / "index.html")
    return res


def _connect(address: str, timeout: float) -> Any:
    """A Dask client, or InvalidInput when the scheduler does not answer in ``timeout``
    seconds. ``Client(timeout=...)`` alone hung 420 s on a server that accepts the
    connection and never answers; the client is made in a daemon thread and abandoned
    (closed once it arrives) past the deadline."""
    from distributed import Client
    box: dict[str, Any] = {}
    gave_up = threading.Event()

    def make() -> None:
        try:
            c = Client(address, timeout=timeout, set_as_default=False)
        except BaseException as exc:
            box["error"] = exc
            return
        if gave_up.is_set():
            with contextlib.suppress(Exception):
                c.close(timeout=1)
        box["client"] = c

    t = threading.Thread(target=make, name="fabkit-dask-connect", daemon=True)
    t.start()
    t.join(timeout + 2.0)
    if t.is_alive():
        gave_up.set()
        raise InvalidInput(f"the Dask scheduler at {address[:100]!r} did not answer within "
                           f"{timeout:g} s; check the address and that the scheduler runs")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, (OSError, TimeoutError, ValueError)):
            raise InvalidInput(f"could not connect to the Dask scheduler at {address[:100]!r}: "
                               f"{str(exc)[:200]}") from None
        raise exc
    return box["client"]


def _dask(payload: list[tuple[str, str]], address: str,
          progress: Callable[[dict[str, Any]], None] | None,
          job_timeout: float | None = None,
          connect_timeout: float = 10.0) -> list[dict[str, Any]]:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InvalidInput("--scheduler needs dask.distributed: pip install 'fabkit[dask]'"
                           ) from None
    if "://" not in address or address.split("://")[0] not in ("tcp", "tls", "inproc", "ws",
                                                                 "wss", "ucx"):
        raise InvalidInput(f"--scheduler {address[:100]!r} is not a Dask scheduler address; "
                           "give tcp://HOST:PORT")
    client = _connect(address, connect_timeout)
    quiet = _quiet_dask()  # its own tracebacks of a lost connection are not the user's
    try:
        futures = [client.submit(run_one, js, od, pure=False) for js, od in payload]
        # one deadline for all: each job's timeout, times the rounds the cluster needs
        wait = None if job_timeout is None else job_timeout * len(payload) + connect_timeout
        return _collect(client, futures, payload, address, progress, job_timeout, wait,
                        connect_timeout)
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=2)
        quiet()


#: seconds without a finished job after which the scheduler is asked whether it still answers
PING = 10.0


def _collect(client: Any, futures: list[Any], payload: list[tuple[str, str]], address: str,
             progress: Callable[[dict[str, Any]], None] | None, job_timeout: float | None,
             wait: float | None, connect_timeout: float) -> list[dict[str, Any]]:
    """The jobs' results as they finish. A scheduler that dies (the client loses it and
    cancels the futures) or stops answering (asked after :data:`PING` s without a
    finished job; no answer in ``connect_timeout`` s) fails every job not yet back, each
    with what happened and what to do; past ``wait`` the rest time out."""
    results: list[dict[str, Any]] = [{} for _ in payload]
    pending = dict(enumerate(futures))
    start = last = time.monotonic()
    lost: str | None = None
    while pending and lost is None:
        for i, fut in list(pending.items()):
            if not fut.done():
                continue
            del pending[i]
            try:
                r = fut.result()
            except Exception as exc:  # run_one never raises: the connection failed
                lost = str(getattr(exc, "reason", "") or "") or \
                    f"{type(exc).__name__}: {' '.join(str(exc).split())[:120]}"
                r = _lost(payload[i][0], address, lost)
            results[i] = r
            last = time.monotonic()
            if progress:
                progress(r)
        if not pending or lost is not None:
            break
        now = time.monotonic()
        if wait is not None and now - start > wait:
            for i, fut in pending.items():
                fut.cancel()
                results[i] = _timed_out(payload[i][0], job_timeout, float(wait))
                if progress:
                    progress(results[i])
            return results
        if now - last >= PING:
            lost = _no_answer(client, connect_timeout)
            last = time.monotonic()
        time.sleep(0.05)
    for i, fut in pending.items():
        with contextlib.suppress(Exception):
            fut.cancel()
        results[i] = _lost(payload[i][0], address, lost or "lost")
        if progress:
            progress(results[i])
    return results


def _no_answer(client: Any, timeout: float) -> str | None:
    """None when the scheduler answers within ``timeout`` s, else what went wrong."""
    try:
        client.sync(client.scheduler.identity, callback_timeout=timeout)
    except Exception as exc:
        if isinstance(exc, TimeoutError):
            return f"no answer within {timeout:g} s"
        return f"{type(exc).__name__}: {' '.join(str(exc).split())[:120]}"
    return None


def _lost(job_json: str, address: str, why: str) -> dict[str, Any]:
    return {"name": _name(job_json), "ok": False, "kind": "scheduler", "out": None,
            "seconds": 0.0,
            "error": f"the Dask scheduler at {address[:100]!r} was lost before this job's "
                     f"result came back ({why}); a worker that still finishes the job "
                     "writes its folder whole, else it holds the previous run; check the "
                     "scheduler and run the batch again"}


def _quiet_dask() -> Callable[[], None]:
    """Silence distributed's loggers (they print tracebacks of a lost scheduler); return
    the function that restores them."""
    import logging
    saved = []
    for name in ("distributed", "distributed.client", "distributed.core",
                 "distributed.comm", "distributed.batched"):
        lg = logging.getLogger(name)
        saved.append((lg, lg.level))
        lg.setLevel(logging.CRITICAL)

    def restore() -> None:
        for lg, level in saved:
            lg.setLevel(level)
    return restore

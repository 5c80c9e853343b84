"""What a pool worker runs. Imported first in every worker process, before numpy.

Importing this module pins the BLAS/OpenMP thread pools to one thread (two processes at
two threads each were measured 3-5x slower than two at one thread on the reference
machine): the environment variables must be set before numpy is first imported.
It must therefore import nothing heavy at module level.

A worker is started by :class:`followbench.bench.pool.Pool` as
``python -m followbench.bench._worker CONN_FD BEAT_FD PARENT_PID``: it dies with its
parent (:func:`followbench.guard.set_parent_death_signal`), ignores Ctrl-C (the driver
handles it), sends whatever is printed to stderr, and then serves chunks of jobs over the
connection, one result row per message as each episode ends, while its
:class:`~followbench.guard.Heartbeat` tells the driver which job and which planner call it
is in (so that the driver can enforce the time limits from outside).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Any

#: Environment variables that cap the threads of BLAS / OpenMP / numexpr pools.
THREAD_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}

os.environ.update(THREAD_ENV)


_torch_pinned = False


def pin_torch() -> None:
    """``torch.set_num_threads(1)`` and one inter-op thread, once torch is imported (its
    intra-op pool already follows ``OMP_NUM_THREADS=1``). Importing torch costs seconds, so
    a worker does not import it for planners that do not use it."""
    global _torch_pinned
    if _torch_pinned or "torch" not in sys.modules:
        return
    _torch_pinned = True
    try:
        import torch

        torch.set_num_threads(1)
        torch.set_num_interop_threads(1)
    except Exception:  # noqa: BLE001 - torch refuses a late interop call, or is broken; keep going
        pass


def init_worker(ignore_sigint: bool = True) -> None:
    """One thread everywhere (env vars, torch when loaded), SIGINT left to the driver."""
    os.environ.update(THREAD_ENV)
    pin_torch()
    if ignore_sigint:
        # Ctrl-C goes to the whole process group; the driver handles it and ends the workers.
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_chunk(jobs: list[Any], log_dir: str | None, limits: Any = None) -> list[dict[str, Any]]:
    """Run a chunk of :class:`~followbench.bench.jobs.EpisodeJob` in this process and return their rows."""
    from followbench.bench.jobs import run_job

    return [run_job(job, log_dir=log_dir, limits=limits) for job in jobs]


_LOCAL_POOL: Any = None


def run_chunk_ray(jobs: list[Any], log_dir: str | None, limits: Any = None) -> list[dict[str, Any]]:
    """Ray task body: the chunk runs in a supervised child process of this Ray worker (kept
    for the next tasks), so that a planner that blocks past a time limit, or kills its
    process, costs its own episode only; this task always returns every row."""
    global _LOCAL_POOL
    init_worker(ignore_sigint=False)
    from followbench.bench.pool import Pool

    if _LOCAL_POOL is None:
        _LOCAL_POOL = Pool(1)
    rows: list[dict[str, Any]] = []
    for batch in _LOCAL_POOL.run(jobs, log_dir=log_dir, limits=limits, chunksize=max(1, len(jobs))):
        rows.extend(batch)
    return rows


def serve(conn: Any, beat: Any) -> None:
    """The worker loop. Messages in: ``("run", chunk_id, jobs, log_dir, limits, log_paths)``
    or ``None`` (exit); out: ``("row", chunk_id, index, row)`` per job, ``("done", chunk_id)``."""
    from followbench.bench.jobs import run_job
    from followbench.guard import CALL_T0, JOB_INDEX, JOB_T0, STEP

    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        _, chunk_id, jobs, log_dir, limits, log_paths = msg
        for i, job in enumerate(jobs):
            pin_torch()
            t0 = time.monotonic()
            beat[CALL_T0] = 0.0
            beat[STEP] = 0.0
            beat[JOB_INDEX] = i
            beat[JOB_T0] = t0
            row = run_job(
                job, log_dir, limits=limits, log_path=(log_paths or {}).get(job.key), beat=beat, started_at=t0
            )
            beat[JOB_T0] = 0.0
            conn.send(("row", chunk_id, i, row))
        conn.send(("done", chunk_id))


def main(argv: list[str]) -> None:
    from multiprocessing.connection import Connection

    from followbench.guard import PID, Heartbeat, redirect_stdout_for_good, set_parent_death_signal

    conn_fd, beat_fd, parent = (int(a) for a in argv[1:4])
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_parent_death_signal(parent)
    redirect_stdout_for_good()
    conn = Connection(conn_fd)
    beat = Heartbeat(beat_fd)
    try:
        _, paths = conn.recv()
    except (EOFError, OSError):
        return
    sys.path[:0] = [p for p in paths if p not in sys.path]
    init_worker()
    beat[PID] = os.getpid()
    conn.send(("ready", os.getpid()))
    serve(conn, beat)


if __name__ == "__main__":  # pragma: no cover - run as a child process
    main(sys.argv)

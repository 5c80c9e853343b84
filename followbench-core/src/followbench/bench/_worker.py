"""What a pool worker runs. Imported first in every worker process, before numpy.

Importing this module pins the BLAS/OpenMP thread pools to one thread (two processes at
two threads each were measured 3-5x slower than two at one thread on the reference
machine): the environment variables must be set before numpy is first imported.
It must therefore import nothing heavy at module level.
"""

from __future__ import annotations

import importlib.util
import os
import signal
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


def init_worker(ignore_sigint: bool = True) -> None:
    """Pool initialiser: one thread everywhere (env vars, torch), SIGINT left to the driver."""
    os.environ.update(THREAD_ENV)
    if importlib.util.find_spec("torch") is not None:
        try:
            import torch

            torch.set_num_threads(1)
            torch.set_num_interop_threads(1)
        except Exception:  # noqa: BLE001 - torch may refuse a second interop call or be broken; keep going
            pass
    if ignore_sigint:
        # Ctrl-C goes to the whole process group; the driver handles it and ends the workers.
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_chunk(jobs: list[Any], log_dir: str | None) -> list[dict[str, Any]]:
    """Run a chunk of :class:`~followbench.bench.jobs.EpisodeJob` and return their rows."""
    from followbench.bench.jobs import run_job

    return [run_job(job, log_dir=log_dir) for job in jobs]


def run_chunk_ray(jobs: list[Any], log_dir: str | None) -> list[dict[str, Any]]:
    """Ray task body: pin threads (the worker may be reused by other tasks), then run."""
    init_worker(ignore_sigint=False)
    return run_chunk(jobs, log_dir)

"""Benchmark sweeps: suites -> jobs -> executors -> a resumable results store -> reports.

``import followbench.bench`` is cheap (no numpy, no plugin discovery): process-pool workers
import this package before they pin their BLAS/OpenMP threads. The pieces:

* :mod:`followbench.bench.jobs`: :class:`~followbench.bench.jobs.EpisodeJob` (one episode,
  content-hash key) and :func:`~followbench.bench.jobs.run_job` (job -> result row);
* :mod:`followbench.bench.store`: the SQLite results store (WAL, resumable, versioned);
* :mod:`followbench.bench.executors`: ``inline``, ``process`` (default) and ``ray``;
* :mod:`followbench.bench.sweep`: suite -> jobs, and the driver loop;
* :mod:`followbench.bench.report`: tables, figures and ``index.html`` from a store.

See docs/sweeps.md.
"""

from __future__ import annotations

__all__: list[str] = []

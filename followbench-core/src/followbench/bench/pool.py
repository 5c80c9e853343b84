"""Supervised worker processes: the process executor's pool, the body of every Ray task,
and ``fb run``'s episode process.

Each worker is a child process (``python -m followbench.bench._worker``, so it works under
any host: a terminal, pytest, a Ray worker) with one connection to the driver and one
:class:`~followbench.guard.Heartbeat`. The driver sends a chunk of jobs; the worker sends
each job's row as the episode ends and records in the heartbeat which job and which
planner call it is in. The driver, polling every :data:`POLL_S`:

* enforces the time limits from outside: a worker whose ``plan()`` call, or whose episode,
  runs :func:`~followbench.guard.hard_limit_s` past its limit (the in-process limit having
  failed: native code that does not return, a planner that swallows the interruption) is
  killed, its episode stored as ``planner_error`` / ``timeout`` with the reason, the rest of
  its chunk handed to a fresh worker (the episodes already finished are kept, none is rerun);
* attributes a worker's death to the job it was running (the heartbeat says which): during a
  planner call it is that planner's error (``planner_error``), elsewhere an infrastructure
  ``error`` row; a worker stopped from outside by SIGTERM / SIGINT / SIGHUP is not the job's
  fault and its job is rerun (twice at most);
* kills every worker when the pool is closed or the driver is interrupted; a worker whose
  driver dies (even by SIGKILL) dies too (parent-death signal).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from followbench.bench import _worker
from followbench.bench.jobs import EpisodeJob, failed_row
from followbench.errors import FollowbenchError
from followbench.guard import CALL_KIND, CALL_T0, CALLS, JOB_INDEX, JOB_T0, STEP, Heartbeat, TimeLimits, hard_limit_s

__all__ = ["POLL_S", "Pool", "run_isolated"]

#: How often (s) the driver looks at the workers' heartbeats when no row arrives.
POLL_S = 0.1
#: A job whose worker is stopped from outside (SIGTERM, SIGINT, SIGHUP) is rerun this often at most.
MAX_REQUEUES = 2
_OUTSIDE_STOPS = {-signal.SIGTERM, -signal.SIGINT, -signal.SIGHUP}
#: Consecutive workers that die before they are ready before the pool gives up.
MAX_START_FAILURES = 3

Claim = Callable[[list[EpisodeJob]], list[EpisodeJob]]
Batch = list[dict[str, Any]]


@dataclass(slots=True)
class _Chunk:
    id: int
    jobs: list[EpisodeJob]
    received: int = 0


def _exit_text(rc: int | None) -> str:
    if rc is None:
        return "still running"
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit code {rc}"


class _Worker:
    """One child process, its connection and its heartbeat."""

    def __init__(self) -> None:
        parent_sock, child_sock = socket.socketpair()
        self.beat = Heartbeat()
        env = dict(os.environ)
        env.update(_worker.THREAD_ENV)
        try:
            err: Any = sys.stderr.fileno()
        except (AttributeError, OSError, ValueError):
            err = None
        try:
            self.proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "followbench.bench._worker",
                    str(child_sock.fileno()),
                    str(self.beat.fd),
                    str(os.getpid()),
                ],
                pass_fds=(child_sock.fileno(), self.beat.fd),
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=err,  # the worker's stdout is our stderr: stdout belongs to the CLI
                stderr=err,
            )
        except OSError as exc:
            parent_sock.close()
            child_sock.close()
            self.beat.close()
            raise FollowbenchError(f"cannot start a worker process ({exc.strerror or exc})") from None
        child_sock.close()
        self.conn = Connection(parent_sock.detach())
        self.ready = False
        self.dead = False
        self.chunk: _Chunk | None = None
        try:
            self.conn.send(("init", list(sys.path)))
        except OSError:  # it died at once: the pool buries it like any dead worker
            self.dead = True

    @property
    def pid(self) -> int:
        return int(self.proc.pid)

    def submit(self, chunk: _Chunk, log_dir: str | None, limits: TimeLimits, log_paths: dict[str, str] | None) -> None:
        self.chunk = chunk
        try:
            self.conn.send(("run", chunk.id, chunk.jobs, log_dir, limits, log_paths))
        except OSError:  # it died meanwhile: the next poll buries it and requeues the chunk
            self.dead = True

    def drain(self) -> Batch:
        """Every message that has arrived; marks the worker dead on end of file."""
        rows: Batch = []
        while not self.dead:
            try:
                if not self.conn.poll():
                    break
                msg = self.conn.recv()
            except (EOFError, OSError):
                self.dead = True
                break
            tag = msg[0]
            if tag == "ready":
                self.ready = True
            elif tag == "row":
                _, cid, i, row = msg
                if self.chunk is not None and cid == self.chunk.id:
                    self.chunk.received = i + 1
                    rows.append(row)
            elif tag == "done" and self.chunk is not None and msg[1] == self.chunk.id:
                self.chunk = None
        if not self.dead and self.proc.poll() is not None:
            self.dead = True
            rows += self.drain_after_death()
        return rows

    def drain_after_death(self) -> Batch:
        rows: Batch = []
        with contextlib.suppress(EOFError, OSError):
            while self.conn.poll():
                msg = self.conn.recv()
                if msg[0] == "row" and self.chunk is not None and msg[1] == self.chunk.id:
                    self.chunk.received = msg[2] + 1
                    rows.append(msg[3])
                elif msg[0] == "done":
                    self.chunk = None
                elif msg[0] == "ready":
                    self.ready = True
        return rows

    def kill(self) -> None:
        with contextlib.suppress(OSError):
            self.proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        self.dead = True

    def close(self, graceful: bool) -> None:
        if graceful and self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.conn.send(None)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=2)
        if self.proc.poll() is None:
            self.kill()
        with contextlib.suppress(OSError):
            self.conn.close()
        self.beat.close()


class Pool:
    """``size`` supervised worker processes, started on demand and reused across
    :meth:`run` calls until :meth:`close`."""

    def __init__(self, size: int) -> None:
        self.size = max(1, int(size))
        self.workers: list[_Worker | None] = [None] * self.size
        self._next_chunk = 0
        self._start_failures = 0

    # ------------------------------------------------------------------ lifecycle
    def close(self, graceful: bool = True) -> None:
        """End every worker (``graceful``: ask first, kill after 2 s)."""
        for i, w in enumerate(self.workers):
            if w is not None:
                w.close(graceful)
                self.workers[i] = None

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, exc_type: Any, *exc: object) -> None:
        self.close(graceful=exc_type is None)

    def pids(self) -> list[int]:
        return [w.pid for w in self.workers if w is not None]

    def _worker(self, slot: int) -> _Worker:
        w = self.workers[slot]
        if w is None:
            w = self.workers[slot] = _Worker()
        return w

    # ------------------------------------------------------------------ running
    def run(
        self,
        jobs: Sequence[EpisodeJob],
        *,
        log_dir: str | None = None,
        limits: TimeLimits | None = None,
        chunksize: int = 1,
        claim: Claim | None = None,
        log_paths: dict[str, str] | None = None,
    ) -> Iterator[Batch]:
        """Run ``jobs`` and yield batches of rows as they arrive. ``claim`` filters each
        chunk right before it is sent (jobs another driver runs are left out)."""
        from followbench.bench.executors import _chunks

        limits = limits if limits is not None else TimeLimits()
        queue: deque[list[EpisodeJob]] = deque(_chunks(jobs, max(1, chunksize)))
        requeues: dict[str, int] = {}
        while True:
            batch: Batch = []
            for slot in range(self.size):
                if not queue:
                    break
                w = self.workers[slot]
                if w is not None and (w.chunk is not None or w.dead):
                    continue
                chunk = self._claim_next(queue, claim)
                if chunk is None:
                    break
                self._worker(slot).submit(chunk, log_dir, limits, log_paths)
            busy = [w for w in self.workers if w is not None and (w.chunk is not None or w.dead)]
            if not busy:
                if not queue:
                    return
                continue
            ready = (
                set(wait([w.conn for w in busy if not w.dead], timeout=POLL_S))
                if any(not w.dead for w in busy)
                else set()
            )
            for w in busy:
                if w.conn in ready or w.proc.poll() is not None:
                    batch += w.drain()
            batch += self._enforce_limits(busy, limits, queue)
            for slot, w in enumerate(self.workers):
                if w is not None and w.dead:
                    batch += self._bury(w, queue, requeues)
                    self.workers[slot] = None
            if batch:
                yield batch

    def _claim_next(self, queue: deque[list[EpisodeJob]], claim: Claim | None) -> _Chunk | None:
        while queue:
            jobs = queue.popleft()
            if claim is not None:
                jobs = claim(jobs)
            if jobs:
                self._next_chunk += 1
                return _Chunk(self._next_chunk, list(jobs))
        return None

    def _enforce_limits(self, busy: list[_Worker], limits: TimeLimits, queue: deque[list[EpisodeJob]]) -> Batch:
        rows: Batch = []
        now = time.monotonic()
        for w in busy:
            if w.dead or w.chunk is None:
                continue
            job_t0, call_t0 = w.beat[JOB_T0], w.beat[CALL_T0]
            reason: tuple[str, str] | None = None
            if limits.call_s is not None and call_t0 > 0 and now - call_t0 > hard_limit_s(limits.call_s):
                what = CALLS.get(int(w.beat[CALL_KIND]), "plan()")
                reason = (
                    "planner_error",
                    f"{what} did not return within the per-call limit of {limits.call_s:g} s "
                    f"(its worker process was stopped after {now - call_t0:.1f} s)",
                )
            elif limits.episode_s is not None and job_t0 > 0 and now - job_t0 > hard_limit_s(limits.episode_s):
                reason = (
                    "timeout",
                    f"the episode exceeded its wall-time limit of {limits.episode_s:g} s "
                    f"(its worker process was stopped after {now - job_t0:.1f} s)",
                )
            if reason is None:
                continue
            step = int(w.beat[STEP])
            index = int(w.beat[JOB_INDEX])
            w.kill()
            rows += w.drain_after_death()
            chunk, w.chunk = w.chunk, None
            if chunk is not None and chunk.received < len(chunk.jobs):
                if index == chunk.received:
                    rows.append(failed_row(chunk.jobs[chunk.received], reason[0], reason[1], steps=step))
                    chunk.received += 1
                if chunk.received < len(chunk.jobs):
                    queue.appendleft(chunk.jobs[chunk.received :])  # its chunk-mates: not started, not lost
        return rows

    def _bury(self, w: _Worker, queue: deque[list[EpisodeJob]], requeues: dict[str, int]) -> Batch:
        """A dead worker: its running job's row (or a rerun), the rest of its chunk requeued."""
        rows: Batch = []
        try:
            rc: int | None = w.proc.wait(timeout=5)  # its connection closed: it is exiting
        except subprocess.TimeoutExpired:  # it closed the connection but lives on: end it
            w.kill()
            rc = w.proc.poll()
        chunk = w.chunk
        if not w.ready and chunk is not None and chunk.received == 0 and rc is not None and rc not in _OUTSIDE_STOPS:
            self._start_failures += 1
            if self._start_failures >= MAX_START_FAILURES:
                w.close(graceful=False)
                raise FollowbenchError(
                    f"worker processes die as they start ({_exit_text(rc)}); run with --executor inline to see why"
                )
        elif w.ready:
            self._start_failures = 0
        if chunk is not None and chunk.received < len(chunk.jobs):
            job = chunk.jobs[chunk.received]
            rest = chunk.jobs[chunk.received + 1 :]
            started = w.beat[JOB_T0] > 0 and int(w.beat[JOB_INDEX]) == chunk.received
            if rc in _OUTSIDE_STOPS and requeues.get(job.key, 0) < MAX_REQUEUES:
                requeues[job.key] = requeues.get(job.key, 0) + 1
                rest = [job, *rest]
            elif not w.ready and not started:
                rest = [job, *rest]  # it never started: try it on the next worker
            elif started and w.beat[CALL_KIND] > 0:
                what = CALLS.get(int(w.beat[CALL_KIND]), "plan()")
                rows.append(
                    failed_row(
                        job,
                        "planner_error",
                        f"the worker process died during {what} ({_exit_text(rc)})",
                        steps=int(w.beat[STEP]),
                    )
                )
            else:
                rows.append(
                    failed_row(job, "error", f"the worker process died while running this episode ({_exit_text(rc)})")
                )
            if rest:
                queue.appendleft(rest)
        w.chunk = None
        w.close(graceful=False)
        return rows


def run_isolated(
    job: EpisodeJob, *, limits: TimeLimits | None = None, log_path: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """Run one job in a supervised child process (``fb run``) and return its row: the time
    limits hold whatever the planner does, and its crash is its episode's."""
    paths = {job.key: str(log_path)} if log_path is not None else None
    rows: Batch = []
    with Pool(1) as pool:
        for batch in pool.run([job], limits=limits, log_paths=paths):
            rows += batch
    return rows[0]

"""Containment of third-party code (planners, scenarios, plugins): what it raises, what it
prints, how long it runs, and what happens to its processes.

* :func:`is_user_interrupt` tells a real Ctrl-C / SIGTERM of this process from a
  ``KeyboardInterrupt`` or other ``BaseException`` raised by plugin code: everything but
  the former is contained where plugin code is called (the episode ends as
  ``planner_error``, the plugin is listed as failed);
* :func:`stdout_to_stderr` sends whatever is printed inside it, by Python or by native
  code, to stderr: stdout belongs to the CLI (``--json`` always parses);
* :class:`CallGuard` enforces the per-call and per-episode wall-time limits in-process
  (the *soft* limit: ``SIGALRM`` raises :class:`LimitExceeded` inside the planner's call)
  and publishes the current call in a :class:`Heartbeat` for a supervising process, which
  enforces the same limits from outside (the *hard* limit: it kills the worker);
* :func:`set_parent_death_signal` makes a worker process die with its parent.

See docs/architecture.md, "Errors", for the guarantees this gives.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import math
import mmap
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from followbench.errors import ParamError

__all__ = [
    "DEFAULT_CALL_LIMIT_S",
    "DEFAULT_EPISODE_LIMIT_S",
    "CallGuard",
    "Heartbeat",
    "LimitExceeded",
    "Terminated",
    "TimeLimits",
    "hard_limit_s",
    "install_cli_signal_handlers",
    "is_user_interrupt",
    "set_parent_death_signal",
    "stdout_to_stderr",
]


#: Default per-call wall-time limit (s) of each ``plan()`` call. Generous: it catches hung
#: planners, it does not judge speed (use real-time mode for that).
DEFAULT_CALL_LIMIT_S = 5.0
#: Default wall-time limit (s) of one episode: the planner's construction and ``reset()``,
#: the world and its N_min, every step, the metrics and the log. The longest protocol
#: episode (N_max about 1200 steps) of a planner taking 100 ms per step takes about 2 minutes.
DEFAULT_EPISODE_LIMIT_S = 600.0


@dataclass(frozen=True, slots=True, kw_only=True)
class TimeLimits:
    """The wall-time limits of a run, in seconds; ``None`` (or 0 on the command line) turns
    one off. ``call_s`` bounds each ``plan()`` call (termination ``planner_error``),
    ``episode_s`` one whole episode (termination ``timeout``)."""

    call_s: float | None = DEFAULT_CALL_LIMIT_S
    episode_s: float | None = DEFAULT_EPISODE_LIMIT_S

    def __post_init__(self) -> None:
        for name in ("call_s", "episode_s"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise ParamError(f"time limit {name} must be a number of seconds >= 0 (0: no limit), got {value!r}")
            object.__setattr__(self, name, None if value == 0 or math.isinf(value) else float(value))

    @classmethod
    def merge(cls, *layers: dict[str, float | None]) -> TimeLimits:
        """Defaults, then each layer's values that are set (suite, then command line)."""
        values: dict[str, float | None] = {}
        for layer in layers:
            values.update({k: v for k, v in layer.items() if v is not None})
        return cls(**values)

    def describe(self) -> str:
        call = "none" if self.call_s is None else f"{self.call_s:g} s"
        ep = "none" if self.episode_s is None else f"{self.episode_s:g} s"
        return f"per-call limit {call}, per-episode limit {ep}"


class LimitExceeded(BaseException):  # noqa: N818 - raised into planner code: not an Exception on purpose
    """Raised inside a planner call by the soft time limit. A ``BaseException`` so that a
    planner's ``except Exception`` does not swallow it. ``kind`` is ``call`` or ``episode``."""

    def __init__(self, kind: str, limit_s: float) -> None:
        super().__init__(kind, limit_s)
        self.kind = kind
        self.limit_s = limit_s


class Terminated(BaseException):  # noqa: N818 - the SIGTERM counterpart of KeyboardInterrupt
    """Raised in the main thread by the CLI's SIGTERM handler (``timeout``, Slurm, ``docker stop``)."""


# ---------------------------------------------------------------------- interrupts

_sigint_seen = False
_handlers_installed = False


def _on_sigint(signum: int, frame: Any) -> None:
    global _sigint_seen
    _sigint_seen = True
    raise KeyboardInterrupt


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated


def install_cli_signal_handlers() -> None:
    """SIGINT raises ``KeyboardInterrupt`` as usual but is remembered (so that a
    ``KeyboardInterrupt`` raised by plugin code is not mistaken for Ctrl-C); SIGTERM raises
    :class:`Terminated`. Main thread only; a no-op elsewhere."""
    global _handlers_installed
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _on_sigterm)
    _handlers_installed = True


def is_user_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is this process being interrupted (Ctrl-C, SIGTERM) rather than
    something plugin code raised. Where SIGINT is ignored (pool workers) every
    ``KeyboardInterrupt`` is the code's; where :func:`install_cli_signal_handlers` ran, only
    one after a real SIGINT is the user's; elsewhere (library use) every one is."""
    if isinstance(exc, Terminated):
        return True
    if not isinstance(exc, KeyboardInterrupt):
        return False
    try:
        handler = signal.getsignal(signal.SIGINT)
    except ValueError:  # pragma: no cover - not the main interpreter
        return True
    if handler is signal.SIG_IGN:
        return False
    if handler is _on_sigint:
        return _sigint_seen
    return True


# ---------------------------------------------------------------------- stdout


_libc: list[Any] = []


def _fflush_all() -> None:
    """Flush C stdio buffers (native code's ``printf``) before fd 1 changes back."""
    try:
        if not _libc:
            _libc.append(ctypes.CDLL(None))
        _libc[0].fflush(None)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - no libc (Windows)
        pass


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Inside, ``sys.stdout`` is ``sys.stderr`` and file descriptor 1 is a copy of 2, so
    that Python ``print`` and native ``printf`` both land on stderr; restored afterwards."""
    for stream in (sys.stdout, sys.__stdout__):
        with contextlib.suppress(Exception):
            if stream is not None:
                stream.flush()
    saved: int | None = None
    try:
        saved = os.dup(1)
        os.dup2(2, 1)
    except OSError:  # fd 1 or 2 closed: the Python-level redirection still applies
        if saved is not None:
            os.close(saved)
        saved = None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        if saved is not None:
            with contextlib.suppress(Exception):
                if sys.__stdout__ is not None:
                    sys.__stdout__.flush()
            _fflush_all()
            os.dup2(saved, 1)
            os.close(saved)


def redirect_stdout_for_good() -> None:
    """In a worker process: everything printed from now on goes to stderr."""
    with contextlib.suppress(OSError):
        os.dup2(2, 1)
    sys.stdout = sys.stderr


# ---------------------------------------------------------------------- heartbeat

#: Heartbeat slots (float64): when the current job started (``time.monotonic()``, 0 when
#: idle), when the current planner call started (0 outside calls), what the call is
#: (:data:`CALLS`), the step, the job's index in its chunk, and the worker's pid.
JOB_T0, CALL_T0, CALL_KIND, STEP, JOB_INDEX, PID = range(6)
_SLOTS = 8
#: Planner calls as stored in the heartbeat (0: not in planner code).
CALLS = {1: "reset()", 2: "plan()", 3: "the planner's constructor"}
_CALL_CODES = {v: k for k, v in CALLS.items()}


class Heartbeat:
    """A few float64 slots in memory shared between a worker and its supervisor (an
    anonymous file mapped by both). Writes are single aligned 8-byte stores: a reader sees
    either the old or the new value."""

    def __init__(self, fd: int | None = None) -> None:
        size = 8 * _SLOTS
        if fd is None:
            fd = _anonymous_file(size)
            self.owner = True
        else:
            self.owner = False
        self.fd = fd
        self._mm = mmap.mmap(fd, size)
        self._v = (ctypes.c_double * _SLOTS).from_buffer(self._mm)

    def __getitem__(self, i: int) -> float:
        return float(self._v[i])

    def __setitem__(self, i: int, value: float) -> None:
        self._v[i] = value

    def close(self) -> None:
        with contextlib.suppress(Exception):
            del self._v
            self._mm.close()
        with contextlib.suppress(OSError):
            os.close(self.fd)


def _anonymous_file(size: int) -> int:
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("followbench-heartbeat", 0)
    else:  # pragma: no cover - macOS
        fd, name = tempfile.mkstemp(prefix="followbench-heartbeat-")
        os.unlink(name)
    os.ftruncate(fd, size)
    return fd


def hard_limit_s(limit_s: float) -> float:
    """When a supervisor stops a worker whose call or episode overran ``limit_s``: 2 s plus
    10 % after the soft limit, so that the in-process limit, which keeps the episode's log,
    acts first whenever it can."""
    return limit_s + 2.0 + 0.1 * limit_s


# ---------------------------------------------------------------------- the per-call guard


def _limit(value: float | None) -> float | None:
    return None if value is None or value <= 0 or not math.isfinite(value) else float(value)


class CallGuard:
    """Wraps every call of an episode into planner code.

    ``enter(what, step)`` before ``reset()`` / ``plan()``, ``exit()`` right after. While a
    call runs, ``SIGALRM`` is armed for the earlier of the per-call and the per-episode
    deadline and raises :class:`LimitExceeded` inside the call (main thread only, and only
    when nothing else uses ``SIGALRM``); a :class:`Heartbeat`, when given, records the call
    for a supervisor. ``started_at`` (``time.monotonic()``) is where the episode's limit
    counts from. Use as a context manager: the previous ``SIGALRM`` handler is restored.
    """

    def __init__(
        self,
        call_s: float | None,
        episode_s: float | None,
        *,
        started_at: float | None = None,
        beat: Heartbeat | None = None,
        alarm: bool = True,
    ) -> None:
        self.call_s = _limit(call_s)
        self.episode_s = _limit(episode_s)
        self.started_at = time.monotonic() if started_at is None else started_at
        self.beat = beat
        self._in_call = False
        self._kind = "call"
        self._deadline: float | None = None
        self._armed_until = 0.0  # when the armed timer fires (time.monotonic()), 0 when disarmed
        self._previous: Any = None
        self.alarm = (
            alarm
            and (self.call_s is not None or self.episode_s is not None)
            and hasattr(signal, "setitimer")
            and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None)
        )

    def __enter__(self) -> CallGuard:
        if self.alarm:
            self._previous = signal.signal(signal.SIGALRM, self._on_alarm)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.alarm:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._previous if self._previous is not None else signal.SIG_DFL)
            self.alarm = False

    @property
    def episode_deadline(self) -> float | None:
        return None if self.episode_s is None else self.started_at + self.episode_s

    def episode_over(self) -> bool:
        d = self.episode_deadline
        return d is not None and time.monotonic() > d

    def _on_alarm(self, signum: int, frame: Any) -> None:
        self._armed_until = 0.0
        if not self._in_call or self._deadline is None:
            return  # armed for an earlier call that returned in time
        now = time.monotonic()
        if now >= self._deadline - 1e-3:
            self._in_call = False
            limit = self.call_s if self._kind == "call" else self.episode_s
            raise LimitExceeded(self._kind, limit or 0.0)
        # armed for an earlier call's deadline: wait for this call's
        signal.setitimer(signal.ITIMER_REAL, self._deadline - now)
        self._armed_until = self._deadline

    def enter(self, what: str, step: int, *, per_call: bool = True) -> None:
        """Before a call into planner code; ``per_call=False``: only the episode's limit
        applies (``reset()``, which may build solvers). The timer is re-armed only when it
        is not already armed for a time before this call's deadline (the handler then
        waits for the rest), so a call costs no system call most of the time."""
        now = time.monotonic()
        if self.beat is not None:
            self.beat[STEP] = step
            self.beat[CALL_KIND] = _CALL_CODES.get(what, 0)
            self.beat[CALL_T0] = now if per_call else 0.0
        if self.alarm:
            call_end = None if self.call_s is None or not per_call else now + self.call_s
            ep_end = self.episode_deadline
            deadline: float | None
            if call_end is not None and (ep_end is None or call_end <= ep_end):
                self._kind, deadline = "call", call_end
            else:
                self._kind, deadline = "episode", ep_end
            self._deadline = deadline
            if deadline is not None:
                self._in_call = True
                if not now < self._armed_until <= deadline:
                    signal.setitimer(signal.ITIMER_REAL, max(deadline - now, 1e-4))
                    self._armed_until = deadline

    def exit(self) -> None:
        """Right after the call (the timer stays armed: the next call reuses it)."""
        self._in_call = False
        if self.beat is not None:
            self.beat[CALL_T0] = 0.0
            self.beat[CALL_KIND] = 0.0


# ---------------------------------------------------------------------- worker processes

_PR_SET_PDEATHSIG = 1


def set_parent_death_signal(parent_pid: int) -> None:
    """Make this process die when ``parent_pid`` does: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``
    on Linux (the kernel kills it even when it is stuck in native code), plus a thread that
    polls the parent elsewhere; exits at once if the parent is already gone."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent_pid:
        os._exit(0)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, name="followbench-parent-watch", daemon=True).start()

"""Planners that misbehave on purpose.

``Misbehaving(how=..., at=k)`` behaves (drives straight at 0.5 m/s) until its ``at``-th
``plan()`` call, then does ``how``; ``how`` names starting with ``reset_`` / ``init_``
misbehave in ``reset()`` / the constructor instead. ``mark`` names a file each ``reset()``
appends a line to (``<pid> <how>``), so a test can count how often an episode ran.
``Steady`` is the well-behaved chunk-mate.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import signal
import sys
import time
from typing import Any

import numpy as np

from followbench.params import ParamSpec
from followbench.types import Command, PlanDebug

HOWS = (
    "none",
    "raise",
    "base_exception",
    "system_exit",
    "keyboard_interrupt",
    "generator_exit",
    "debug_not_plandebug",
    "path_object",
    "path_shape",
    "path_nan",
    "mode_int",
    "info_text",
    "goal_bad",
    "obstacles_bad",
    "v_text",
    "float_raises",
    "tuple",
    "sleep",
    "busy",
    "swallow",
    "block_alarm",
    "exit_process",
    "slow",
    "print",
    "reset_system_exit",
    "reset_sleep",
    "init_print",
    "init_sleep",
    "init_system_exit",
)


class Boom(BaseException):
    """Not an Exception: a planner's ``except Exception`` would not catch it either."""


class _EvilFloat:
    def __float__(self) -> float:
        raise RuntimeError("no float for you")


def _mark(path: str, what: str) -> None:
    if path:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(f"{os.getpid()} {what}\n")


def _print_everywhere(where: str) -> None:
    """Python's print, a raw write to file descriptor 1, and C's printf."""
    print(f"MB-PRINT {where}")
    os.write(1, f"MB-FD1 {where}\n".encode())
    libc = ctypes.CDLL(None)
    libc.printf(f"MB-PRINTF {where}\n".encode())


class Misbehaving:
    name = "mb"
    version = "1"
    params = (
        ParamSpec(name="how", type="str", default="none", choices=HOWS, help="what to do wrong"),
        ParamSpec(name="at", type="int", default=3, low=1, high=100000, help="on which plan() call"),
        ParamSpec(name="slow_s", type="float", default=0.2, low=0.0, high=60.0, help="s per call for how=slow"),
        ParamSpec(name="mark", type="str", default="", help="file each reset() appends to"),
    )

    def __init__(self, how: str = "none", at: int = 3, slow_s: float = 0.2, mark: str = "") -> None:
        self.how, self.at, self.slow_s, self.mark = how, at, slow_s, mark
        if how == "init_print":
            _print_everywhere("__init__")
        elif how == "init_sleep":
            time.sleep(3600)
        elif how == "init_system_exit":
            sys.exit(5)

    def reset(self, context: Any, rng: Any) -> None:
        _mark(self.mark, self.how)
        self.k = 0
        if self.how == "reset_system_exit":
            sys.exit(6)
        if self.how == "reset_sleep":
            time.sleep(3600)
        if self.how == "print":
            _print_everywhere("reset")

    def plan(self, obs: Any) -> Any:
        self.k += 1
        how = self.how
        if how == "slow":
            time.sleep(self.slow_s)
        if self.k != self.at or how in ("none", "slow") or how.startswith(("reset_", "init_")):
            return Command(v=0.5, w=0.0, debug=PlanDebug(mode="follow"))
        if how == "raise":
            raise RuntimeError("planner gave up")
        if how == "base_exception":
            raise Boom("a BaseException from plan()")
        if how == "system_exit":
            sys.exit(4)
        if how == "keyboard_interrupt":
            raise KeyboardInterrupt
        if how == "generator_exit":
            raise GeneratorExit
        if how == "debug_not_plandebug":
            return Command(v=0.5, w=0.0, debug="debug text")  # type: ignore[arg-type]
        if how == "path_object":
            return Command(v=0.5, w=0.0, debug=PlanDebug(path=object()))  # type: ignore[arg-type]
        if how == "path_shape":
            return Command(v=0.5, w=0.0, debug=PlanDebug(path=np.zeros((3, 3))))
        if how == "path_nan":
            return Command(v=0.5, w=0.0, debug=PlanDebug(path=np.full((2, 2), math.nan)))
        if how == "mode_int":
            return Command(v=0.5, w=0.0, debug=PlanDebug(mode=3))  # type: ignore[arg-type]
        if how == "info_text":
            return Command(v=0.5, w=0.0, debug=PlanDebug(info={"cost": "high"}))  # type: ignore[dict-item]
        if how == "goal_bad":
            return Command(v=0.5, w=0.0, debug=PlanDebug(goal=(1.0,)))  # type: ignore[arg-type]
        if how == "obstacles_bad":
            return Command(v=0.5, w=0.0, debug=PlanDebug(obstacles=(np.zeros(3),)))
        if how == "v_text":
            return Command(v="fast", w=0.0)  # type: ignore[arg-type]
        if how == "float_raises":
            return Command(v=_EvilFloat(), w=0.0)  # type: ignore[arg-type]
        if how == "tuple":
            return (0.5, 0.0)
        if how == "sleep":
            time.sleep(3600)
        if how == "busy":
            while True:
                pass
        if how == "swallow":  # catches even the time limit's interruption, forever
            while True:
                with contextlib.suppress(BaseException):
                    time.sleep(3600)
        if how == "block_alarm":  # the in-process limit cannot fire: only the supervisor can stop it
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            time.sleep(3600)
        if how == "exit_process":
            os._exit(7)
        if how == "print":
            _print_everywhere("plan")
        return Command(v=0.5, w=0.0)


class Steady:
    name = "mb-steady"
    version = "1"
    params = (
        ParamSpec(name="tag", type="int", default=0, low=0, high=1000, help="only to make distinct jobs"),
        ParamSpec(name="mark", type="str", default="", help="file each reset() appends to"),
    )

    def __init__(self, tag: int = 0, mark: str = "") -> None:
        self.tag, self.mark = tag, mark

    def reset(self, context: Any, rng: Any) -> None:
        _mark(self.mark, f"steady{self.tag}")

    def plan(self, obs: Any) -> Command:
        return Command(v=0.5, w=0.0, debug=PlanDebug(mode="follow"))


class Printer(Steady):
    """Prints in its constructor, ``reset()`` and every ``plan()`` (Python, fd 1, C)."""

    name = "mb-printer"

    def __init__(self, tag: int = 0, mark: str = "") -> None:
        super().__init__(tag, mark)
        _print_everywhere("__init__")

    def reset(self, context: Any, rng: Any) -> None:
        super().reset(context, rng)
        _print_everywhere("reset")

    def plan(self, obs: Any) -> Command:
        _print_everywhere("plan")
        return super().plan(obs)


class Slow(Steady):
    """Well behaved, 20 ms per call: a sweep that lasts long enough to be signalled."""

    name = "mb-slow"

    def plan(self, obs: Any) -> Command:
        time.sleep(0.02)
        return super().plan(obs)

"""Command-line pieces the results scripts share (ablation.py, paired.py, collision_kinds.py)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from followbench.errors import FollowbenchError, ParamError
from followbench.suite import SeedSelection, parse_seed_selection


def seeds(text: str) -> SeedSelection:
    """argparse type of ``--seeds``: ``N`` or a shard ``A:B``, as ``fb bench --seeds`` takes it."""
    try:
        return parse_seed_selection(text)
    except ParamError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def key_values(items: list[str], what: str) -> dict[str, str]:
    """``KEY=VALUE`` arguments (``--where``, ``--set``, ...) as a dict; a malformed one is a ParamError."""
    out = {}
    for it in items:
        k, sep, v = it.partition("=")
        if not sep or not k:
            raise ParamError(f"{what}: expected KEY=VALUE, got {it!r}")
        out[k] = v
    return out


def add_row_selection(
    ap: argparse.ArgumentParser,
    *,
    suite_required: bool,
    compat_default: str | None,
    compat_choices: tuple[str, ...] | None,
) -> None:
    """The inputs (stores or compact exports) and which of their rows a script reads."""
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--suite", required=suite_required, help="the suite of the episodes (with --seeds: whose seeds)")
    ap.add_argument("--planners", required=True)
    ap.add_argument("--where", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--by", default="scenario")
    ap.add_argument("--compat", default=compat_default, choices=compat_choices)
    ap.add_argument("--seeds", type=seeds, default=None, help="N or A:B (fb bench --seeds) of the suite's entries")


def guarded(main: Callable[[list[str] | None], int], argv: list[str] | None) -> int:
    """``main(argv)``, a followbench error in it one line on stderr and exit code 2."""
    try:
        return main(argv)
    except FollowbenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

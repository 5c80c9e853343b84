"""Output helpers shared by every ``fb`` command: rich tables on a TTY, plain text
otherwise, JSON with ``--json``."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import click

from followbench.errors import ParamError


def is_tty() -> bool:
    return sys.stdout.isatty()


def _cell(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.4g}"
    return str(value)


def print_json(data: Any) -> None:
    """Print ``data`` as JSON (NaN/inf become null)."""
    click.echo(json.dumps(_clean(data), indent=2, sort_keys=False))


def _clean(data: Any) -> Any:
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, Mapping):
        return {str(k): _clean(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_clean(v) for v in data]
    if hasattr(data, "item") and callable(data.item):
        try:
            return _clean(data.item())
        except (TypeError, ValueError):
            pass
    return data


def terminal_width() -> int | None:
    """The width output should fit: ``COLUMNS`` when set (as rich and most tools read it),
    else the terminal's when stdout is one, else ``None`` (no limit: piped text stays one
    line per row, easy to grep)."""
    env = os.environ.get("COLUMNS", "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    if is_tty():
        try:
            return os.get_terminal_size(sys.stdout.fileno()).columns
        except (OSError, ValueError):
            return None
    return None


#: The narrowest a wrapped column gets, whatever the width.
MIN_WRAP_WIDTH = 16


def print_table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[str],
    title: str | None = None,
    json_mode: bool = False,
    wrap: Sequence[str] = (),
) -> None:
    """Print ``rows`` (dicts) with the given ``columns``.

    ``--json``: a JSON list of the row dicts (all keys, not only ``columns``).
    On a TTY: a rich table. Otherwise: plain, tab-free aligned text that is easy to grep.
    ``wrap``: columns that are wrapped (at word boundaries, continuation lines aligned under
    the column) so that the table fits :func:`terminal_width`; the other columns are never
    cut.
    """
    if json_mode:
        print_json(list(rows))
        return
    if is_tty():
        from rich.console import Console
        from rich.table import Table

        table = Table(title=title, title_justify="left")
        for c in columns:
            if c in wrap:
                table.add_column(c, overflow="fold", ratio=1, min_width=MIN_WRAP_WIDTH)
            else:  # with wrapped columns the others are never cut; without, rich shares the width
                table.add_column(c, no_wrap=bool(wrap))
        for r in rows:
            table.add_row(*(_cell(r.get(c)) for c in columns))
        Console().print(table)
        return
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    limit = terminal_width()
    wrapped = [i for i, c in enumerate(columns) if c in wrap]
    if limit is not None and wrapped and sum(widths) + 2 * (len(widths) - 1) > limit:
        fixed = sum(w for i, w in enumerate(widths) if i not in wrapped) + 2 * (len(widths) - 1)
        each = max(MIN_WRAP_WIDTH, (limit - fixed) // len(wrapped))
        for i in wrapped:
            widths[i] = min(widths[i], each)
    if title:
        for line in _wrap_text(title, limit):
            click.echo(line)
    click.echo("  ".join(_fit(c, w) for c, w in zip(columns, widths, strict=True)).rstrip())
    for row in cells:
        parts = [_wrap_text(v, widths[i]) if i in wrapped else [v] for i, v in enumerate(row)]
        for j in range(max(len(p) for p in parts)):
            line = "  ".join((p[j] if j < len(p) else "").ljust(w) for p, w in zip(parts, widths, strict=True))
            click.echo(line.rstrip())


def _fit(text: str, width: int) -> str:
    return text.ljust(width) if len(text) <= width else text[: max(1, width - 1)] + "…"


def _wrap_text(text: str, width: int | None) -> list[str]:
    """``text`` wrapped at word boundaries to ``width`` (a word longer than it is broken)."""
    if width is None or len(text) <= width:
        return [text]
    import textwrap

    return textwrap.wrap(text, width=max(1, width), break_on_hyphens=False) or [""]


def _why(exc: OSError) -> str:
    return str(exc.strerror or exc)


def ensure_dir(path: str | os.PathLike[str], what: str) -> Path:
    """Create the output folder ``path`` (and its parents) now and check that files can be
    written in it, so that a run fails before it computes anything; a one-line
    :class:`~followbench.errors.ParamError` naming ``what`` (e.g. ``--out``) otherwise."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParamError(f"{what} {path}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParamError(f"{what} {path}: cannot create the folder ({_why(exc)})") from None
    try:
        with tempfile.NamedTemporaryFile(dir=p, prefix=".fb-write-test-"):
            pass
    except OSError as exc:
        raise ParamError(f"{what} {path}: cannot write in this folder ({_why(exc)})") from None
    return p


def ensure_parent(path: str | os.PathLike[str], what: str) -> Path:
    """An output file: its folder is created and writable, the path is not a folder."""
    p = Path(path)
    if p.is_dir():
        raise ParamError(f"{what} {path}: is a folder, expected a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise ParamError(f"{what} {path}: exists and is read-only")
    parent = p.parent if str(p.parent) else Path(".")
    for up in (parent, *parent.parents):
        if up.exists():
            if not up.is_dir():
                raise ParamError(f"{what} {path}: {up} is a file, not a folder")
            break
    ensure_dir(parent, what)
    return p


def simulator_note(simulators: Iterable[str]) -> str:
    """``, simulator NAME[, NAME]`` for the simulators other than the reference one (``--compat
    released`` runs ``released-sim``), or ``""``: a run's or a sweep's title names them."""
    others = sorted(set(simulators) - {"reference"})
    return f", simulator {', '.join(others)}" if others else ""

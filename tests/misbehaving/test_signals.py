"""Class 7: SIGTERM (``timeout``, Slurm, ``docker stop``) and SIGKILL of the ``fb bench``
driver leave no worker process behind; SIGTERM stops cleanly (exit code 143), keeps what
is stored, and the same command resumes. Real processes, real signals."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import fb, fb_env

SUITE = "name: signals\nseeds: 12\nplanners: [mb-slow]\nfollow: [{mode: back}]\nscenarios: [mb-walk]\n"
TOTAL = 12


def workers_of(driver: int) -> list[int]:
    """Pids of the worker processes started by ``driver`` (their command line names it)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"followbench.bench._worker" in argv and argv[-2:-1] == [str(driver).encode()]:
            out.append(int(entry.name))
    return out


def stored(store: Path) -> int:
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=1) as c:
            return int(c.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
    except sqlite3.Error:
        return 0


def start(suite: Path, store: Path) -> subprocess.Popen[str]:
    args = [sys.executable, "-m", "followbench.cli.main", "bench", str(suite), "--store", str(store)]
    args += ["--workers", "2", "--chunksize", "1"]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=fb_env())


def wait_for(cond, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGKILL, marks=pytest.mark.slow)])
def test_a_signalled_driver_leaves_no_worker(tmp_path: Path, sig: int) -> None:
    suite = tmp_path / "s.yaml"
    suite.write_text(SUITE)
    store = tmp_path / "r.sqlite"
    proc = start(suite, store)
    try:
        assert wait_for(lambda: stored(store) >= 1 and len(workers_of(proc.pid)) == 2, 120), "no progress"
        pids = workers_of(proc.pid)
        proc.send_signal(sig)  # the driver alone, as `timeout` and `docker stop` do
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == (143 if sig == signal.SIGTERM else -signal.SIGKILL), err
    assert wait_for(lambda: not any(Path(f"/proc/{p}").exists() and _alive(p) for p in pids), 15), "workers left"
    kept = stored(store)
    assert 1 <= kept < TOTAL
    with sqlite3.connect(store) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    if sig == signal.SIGTERM:  # a clean stop: it says so, and the same command resumes
        assert "rerun the same command to resume" in err and "Traceback" not in err
        res = fb("bench", str(suite), "--store", str(store), "--workers", "2", "--json", timeout=300)
        assert res.returncode == 0, res.stderr
        assert stored(store) == TOTAL


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited: it only waits to be reaped by init

"""``followbench.replay.render_log`` / ``fb render``: PNG frames and GIF replays of toy episodes."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from followbench.bench.jobs import make_job, run_job
from followbench.cli.main import cli
from followbench.episode import EpisodeLog
from followbench.errors import FollowbenchError, ParamError
from followbench.plugins import registry as registry_mod
from followbench.replay import render_log

from .test_sweep import install_toy


@pytest.fixture(scope="module")
def log_path(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    tmp = tmp_path_factory.mktemp("replay")
    mp = pytest.MonkeyPatch()
    install_toy(tmp / "site", mp)
    try:
        row = run_job(make_job("chaser", "toy", 2, scenario_params={"humans": 2}), log_dir=tmp / "logs")
        yield Path(row["log_path"])
    finally:
        mp.undo()
        registry_mod.reset_registry()


def test_png_frame_default_last_and_given_step(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    last = render_log(log, tmp_path / "last.png")
    mid = render_log(log, tmp_path / "mid.png", step=5)
    a, b = np.asarray(Image.open(last)), np.asarray(Image.open(mid))
    assert a.shape == b.shape and a.shape[1] == 960 and a.shape[0] % 16 == 0
    assert not np.array_equal(a, b)  # the robot moved
    red = (a[..., 0] > 200) & (a[..., 1] < 90) & (a[..., 2] < 90)
    assert red.sum() > 50  # LiDAR hits / planned path are drawn


def test_gif_frames_stride_and_final_state(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    out = render_log(log, tmp_path / "ep.gif", stride=7, fps=12)
    with Image.open(out) as im:
        n = im.n_frames
        assert 80 <= im.info["duration"] <= 90  # GIF stores centiseconds
    expected = len(range(0, log.n_samples, 7)) + (0 if (log.n_samples - 1) % 7 == 0 else 1)
    assert n == expected


def test_log_without_world_still_renders(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    log.header.pop("world")
    assert render_log(log, tmp_path / "bare.png").stat().st_size > 5000


def test_errors(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    with pytest.raises(ParamError, match=r"must end in .png, .gif or .mp4"):
        render_log(log, tmp_path / "x.avi")
    with pytest.raises(ParamError, match=rf"step must be in \[0, {log.n_samples - 1}\]"):
        render_log(log, tmp_path / "x.png", step=10_000)
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(FollowbenchError, match=r"MP4 replays need imageio and imageio-ffmpeg"):
            render_log(log, tmp_path / "x.mp4")
    else:
        assert render_log(log, tmp_path / "x.mp4", stride=10).stat().st_size > 1000


def test_fb_render_cli(log_path: Path, tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["render", str(log_path), "--out", str(tmp_path / "r.gif"), "--stride", "10"])
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output and (tmp_path / "r.gif").exists()

"""Real-robot logs: the JSON / CSV schema, the example log, and error messages."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from followbench.errors import LogFormatError
from followbench.metrics import compute_metrics, load_real_log

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "real-robot-log"


def sample(t: float, **kw):
    s = {"t": t, "x": t, "y": 0.0, "theta": 0.0, "v": 1.0, "w": 0.0, "target_x": t + 1.5, "target_y": 0.0}
    s.update(kw)
    return s


def write_json(tmp_path, samples, **top):
    p = tmp_path / "log.json"
    p.write_text(json.dumps({"samples": samples, **top}))
    return p


CSV_HEAD = "t,x,y,theta,v,w,target_x,target_y"


def write_csv(tmp_path, text):
    p = tmp_path / "log.csv"
    p.write_text(text)
    return p


def csv_rows(n, head=CSV_HEAD, extra=""):
    rows = [head]
    for i in range(n):
        t = 0.1 * i
        rows.append(f"{t:.1f},{t:.2f},0,0,1,0,{t + 1.5:.2f},0{extra}")
    return "\n".join(rows) + "\n"


def test_example_logs_load_and_evaluate():
    js = load_real_log(EXAMPLE / "follow.json")
    cs = load_real_log(EXAMPLE / "follow.csv")
    assert js.header["source"] == "real" and js.n_samples == 301 and js.dt_s == pytest.approx(0.1)
    assert js.humans_ids.tolist() == [1, 2] and np.isnan(js.humans_pos[0]).all()
    np.testing.assert_allclose(js.robot_pose, cs.robot_pose)
    rj, rc = compute_metrics(js), compute_metrics(cs, n_min_steps=300)
    assert rj["sr"].value == 100.0 and rj["losses"].value == 1
    assert 90.0 < rj["tvr"].value < 100.0
    assert rj["tvr"].value == rc["tvr"].value and rj["ssr"].value == rc["ssr"].value
    assert rj["tin_private"].valid and not rc["tin_private"].valid  # no humans in CSV
    assert rj["angle_deviation"].valid and not rc["angle_deviation"].valid  # no follow config in CSV
    assert not rj["plan_time_mean_ms"].valid


def test_json_roundtrip_values(tmp_path):
    p = write_json(
        tmp_path,
        [sample(0.1 * i, target_visible=i != 3) for i in range(11)],
        n_min_steps=10,
        follow={"mode": "back", "distance_m": 1.5},
    )
    log = load_real_log(p)
    assert log.dt_s == pytest.approx(0.1) and log.target_visible.sum() == 10
    res = compute_metrics(log)
    assert res["tvr"].value == pytest.approx(90.0) and res["path_length"].value == pytest.approx(1.0)
    assert res["tin_tperson"].value == 100.0 and res["angle_deviation"].value == pytest.approx(0.0, abs=1e-9)
    assert not res["asr"].valid  # collisions not recorded
    assert not res["tin_private"].valid and "not recorded" in res["tin_private"].reason


def test_humans_absent_in_some_samples(tmp_path):
    ss = [sample(0.1 * i, humans=[{"id": 7, "x": 0.1 * i, "y": 1.0}] if i >= 5 else []) for i in range(10)]
    log = load_real_log(write_json(tmp_path, ss))
    assert log.humans_ids.tolist() == [7] and np.isnan(log.humans_pos[4, 0]).all()
    res = compute_metrics(log)
    assert res["min_human_distance"].value == pytest.approx(1.0 - 0.445 - 0.3, abs=1e-3)
    assert res["tin_private"].value == pytest.approx(500.0 / 9.0)  # samples 5..9 of 1..9


def test_csv_missing_column(tmp_path):
    p = write_csv(tmp_path, csv_rows(3, head="t,x,y,theta,v,w,target_x").replace(",0\n", "\n"))
    with pytest.raises(LogFormatError) as e:
        load_real_log(p)
    assert str(e.value) == f"{p}: column 'target_y' missing"


def test_csv_nan_cell_names_row_and_line(tmp_path):
    text = csv_rows(5).splitlines()
    text[3] = "0.2,nan,0,0,1,0,1.7,0"
    p = write_csv(tmp_path, "\n".join(text))
    with pytest.raises(LogFormatError) as e:
        load_real_log(p)
    assert str(e.value) == f"{p}: row 2 (line 4) column 'x' is NaN"


def test_csv_typo_column_and_bool(tmp_path):
    p = write_csv(tmp_path, csv_rows(3, head=CSV_HEAD + ",target_visble", extra=",1"))
    with pytest.raises(LogFormatError, match="unknown column 'target_visble' \\(did you mean 'target_visible'\\?\\)"):
        load_real_log(p)
    p = write_csv(tmp_path, csv_rows(3, head=CSV_HEAD + ",target_visible", extra=",maybe"))
    with pytest.raises(LogFormatError, match="row 0 \\(line 2\\) column 'target_visible' is not a boolean"):
        load_real_log(p)
    ok = load_real_log(write_csv(tmp_path, csv_rows(3, head=CSV_HEAD + ",seq", extra=",1")))  # extras ignored
    assert ok.n_samples == 3


def test_json_nan(tmp_path):
    ss = [sample(0.1 * i) for i in range(20)]
    ss[12]["x"] = float("nan")
    p = write_json(tmp_path, ss)
    with pytest.raises(LogFormatError) as e:
        load_real_log(p)
    assert str(e.value) == f"{p}: samples[12].x is NaN"


def test_json_missing_field_and_partial_optional(tmp_path):
    ss = [sample(0.1 * i) for i in range(5)]
    del ss[3]["target_y"]
    p = write_json(tmp_path, ss)
    with pytest.raises(LogFormatError) as e:
        load_real_log(p)
    assert str(e.value) == f"{p}: samples[3].target_y missing"
    ss = [sample(0.1 * i, target_visible=True) for i in range(5)]
    del ss[2]["target_visible"]
    with pytest.raises(LogFormatError, match=r"samples\[2\]\.target_visible missing \(it is given in other"):
        load_real_log(write_json(tmp_path, ss))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("theta", 90.0, "samples[4].theta is 90, outside +-3 pi rad (degrees? theta must be in radians)"),
        ("v", 12.0, "samples[4].v is 12, above 10 m/s (wrong units? v must be in m/s)"),
        ("t", 0.25, "samples[4].t is 0.25 s, not after the previous sample's 0.3 s (time must increase)"),
        ("x", "fast", "samples[4].x is not a number ('fast')"),
        ("target_x", 1000.0, "samples[4].target_x / target_y move the target at"),
    ],
)
def test_json_wrong_units_and_types(tmp_path, field, value, message):
    ss = [sample(0.1 * i) for i in range(8)]
    ss[4][field] = value
    p = write_json(tmp_path, ss)
    with pytest.raises(LogFormatError) as e:
        load_real_log(p)
    assert str(e.value).startswith(f"{p}: {message}")


def test_positions_in_mm_are_caught(tmp_path):
    ss = [sample(0.1 * i, x=100.0 * i) for i in range(5)]  # 1000 mm/s written as "m"
    with pytest.raises(LogFormatError, match=r"samples\[1\]\.x / y move the robot at 1e\+03 m/s"):
        load_real_log(write_json(tmp_path, ss))


def test_json_structure_errors(tmp_path):
    p = tmp_path / "log.json"
    p.write_text("[1, 2]")
    with pytest.raises(LogFormatError, match="expected a JSON object with a 'samples' list"):
        load_real_log(p)
    with pytest.raises(LogFormatError, match="unknown key 'sampels' \\(did you mean 'samples'\\?\\)"):
        p.write_text(json.dumps({"sampels": []}))
        load_real_log(p)
    with pytest.raises(LogFormatError, match="need at least 2"):
        load_real_log(write_json(tmp_path, [sample(0.0)]))
    with pytest.raises(LogFormatError, match="no such file"):
        load_real_log(tmp_path / "missing.json")
    with pytest.raises(LogFormatError, match=r"unsupported real-robot log type '\.txt'"):
        load_real_log(tmp_path / "x.txt")
    ss = [sample(0.1 * i, humans=[{"id": 1, "x": 1.0}]) for i in range(3)]
    with pytest.raises(LogFormatError, match=r"samples\[0\]\.humans\[0\]\.y missing"):
        load_real_log(write_json(tmp_path, ss))

"""Portable numerics (followbench._numerics): which variables are set where, and that they
reach numpy when followbench is imported first."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from followbench._numerics import PORTABLE_ENV, plan

AVX2 = frozenset({"sse4_2", "avx", "avx2", "fma", "bmi2"})
AVX512 = AVX2 | {"avx512f", "avx512bw"}


@pytest.mark.parametrize("flags", [AVX2, AVX512])
def test_x86_64_with_avx2_gets_every_variable(flags: frozenset[str]) -> None:
    add, status = plan({}, "x86_64", flags, numpy_loaded=False)
    assert add == PORTABLE_ENV and status == "portable (x86-64 AVX2)"


@pytest.mark.parametrize(
    ("env", "machine", "flags", "loaded", "status"),
    [
        ({"FB_NUMERICS": "native"}, "x86_64", AVX512, False, "native (FB_NUMERICS=native)"),
        ({"FB_NUMERICS": " Native "}, "x86_64", AVX512, False, "native (FB_NUMERICS=native)"),
        ({}, "aarch64", frozenset({"neon"}), False, "native (a aarch64 CPU, not x86-64)"),
        ({}, "x86_64", None, False, "native (no /proc/cpuinfo: the CPU's features are unknown)"),
        ({}, "x86_64", frozenset({"sse4_2", "avx"}), False, "native (the CPU lacks avx2, fma)"),
        ({}, "x86_64", AVX512, True, "native (numpy was imported before followbench)"),
    ],
)
def test_where_it_does_not_apply_nothing_is_set(
    env: dict[str, str], machine: str, flags: frozenset[str] | None, loaded: bool, status: str
) -> None:
    assert plan(env, machine, flags, numpy_loaded=loaded) == ({}, status)


def test_a_variable_the_user_set_is_kept_and_named() -> None:
    add, status = plan({"OPENBLAS_CORETYPE": "SkylakeX", "MKL_CBWR": "AVX2"}, "AMD64", AVX2, numpy_loaded=False)
    assert "OPENBLAS_CORETYPE" not in add and "MKL_CBWR" not in add
    assert set(add) == set(PORTABLE_ENV) - {"OPENBLAS_CORETYPE", "MKL_CBWR"}
    assert status == "custom (OPENBLAS_CORETYPE set by the user)"


def _probe(code: str, env: dict[str, str]) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


PROBE = """
import json, os, sys
{first}
from followbench import _numerics
import numpy._core._multiarray_umath as m
targets = ("X86_V4", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR")
print(json.dumps({{"status": _numerics.status(), "env": {{k: os.environ.get(k) for k in _numerics.PORTABLE_ENV}},
                  "avx512_on": any(m.__cpu_features__.get(k) for k in targets)}}))
"""


def test_import_followbench_first_pins_numpy_in_a_fresh_process() -> None:
    import os

    from followbench import _numerics

    base = {k: v for k, v in os.environ.items() if k not in PORTABLE_ENV and k != "FB_NUMERICS"}
    got = _probe(PROBE.format(first="import followbench"), base)
    flags = _numerics._cpu_flags()
    if not got["status"].startswith("portable"):
        pytest.skip(f"portable numerics do not apply here: {got['status']}")
    assert got["env"] == PORTABLE_ENV and not got["avx512_on"]
    if flags and "avx512f" in flags:  # numpy would otherwise dispatch to AVX-512 here
        native = _probe(PROBE.format(first="import numpy"), base)
        assert native["status"] == "native (numpy was imported before followbench)" and native["avx512_on"]
        off = _probe(PROBE.format(first="import followbench"), {**base, "FB_NUMERICS": "native"})
        assert off["status"] == "native (FB_NUMERICS=native)" and off["avx512_on"]

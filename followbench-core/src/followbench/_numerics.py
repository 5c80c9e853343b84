"""Portable numerics: the same episode gives the same row on every x86-64 machine with AVX2.

A closed-loop episode is chaotic: a difference in the last bit of one ``arctan2`` grows into
another trajectory within seconds. numpy, OpenBLAS and MKL choose their kernels by the CPU
they run on, and their AVX-512 kernels round differently from their AVX2 ones (numpy's
AVX-512 ``arctan2``, ``power``, ... are SVML's; OpenBLAS's SkylakeX and Haswell kernels
accumulate in other orders). Measured on an AVX-512 machine (Sapphire Rapids) against rows
stored on earlier (AVX2) machines: 11 of 27 Table V episodes gave other metrics for the same key, and
``tests/integration/test_mpc_equivalence.py`` failed; with the variables below, 3 of 27 did
(all three of torch-based ``adap-rpf``) and the test passes (docs/sweeps.md, "Portable numerics").

So ``import followbench`` (which runs :func:`pin`, before anything imports numpy) asks those
libraries for their AVX2 code paths, on Linux x86-64 CPUs that have AVX2 and FMA, through
their documented environment variables (read once, when each library loads; the sweep's
worker processes inherit them):

- ``NPY_DISABLE_CPU_FEATURES``: numpy's AVX-512 dispatch targets (both the names of numpy
  >= 2.4 and the older ones; numpy ignores names it does not know);
- ``OPENBLAS_CORETYPE=Haswell``: the AVX2 kernels of numpy's and scipy's OpenBLAS;
- ``MKL_CBWR=AVX2``: MKL's conditional numerical reproducibility mode (torch);
- ``ATEN_CPU_CAPABILITY=avx2``, ``ONEDNN_MAX_CPU_ISA=AVX2``: torch's own kernels.

A variable the user has set is left as it is. ``FB_NUMERICS=native`` turns this off. Where
it cannot apply (numpy was imported before followbench, another CPU, another OS) the
numerics are native; :func:`status` says which, and every stored row records it
(``versions["numerics"]``), and ``fb doctor`` shows it. The AVX2 paths cost nothing measurable
here (docs/sweeps.md).

This module imports only ``os`` and ``sys``: it runs before numpy.
"""

from __future__ import annotations

import os
import sys

__all__ = ["PORTABLE_ENV", "pin", "plan", "status"]

#: The variables of portable numerics and their values.
PORTABLE_ENV: dict[str, str] = {
    "NPY_DISABLE_CPU_FEATURES": (
        "X86_V4 AVX512_ICL AVX512_SPR AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL"
    ),
    "OPENBLAS_CORETYPE": "Haswell",
    "MKL_CBWR": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
}
#: CPU flags (``/proc/cpuinfo``) the AVX2 code paths need.
_NEEDED_FLAGS = frozenset({"avx", "avx2", "fma"})

_status: str | None = None


def _cpu_flags() -> frozenset[str] | None:
    """The flags of the first CPU in ``/proc/cpuinfo``, ``None`` where there is none (not Linux)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return frozenset(line.partition(":")[2].split())
    except OSError:
        return None
    return None


def plan(
    env: dict[str, str], machine: str, flags: frozenset[str] | None, numpy_loaded: bool
) -> tuple[dict[str, str], str]:
    """What :func:`pin` sets (the variables to add to ``env``) and the status it reports, for
    an environment, a machine (``platform.machine()``), the CPU's flags and whether numpy is
    already imported. Pure: the tests call it with made-up machines."""
    if env.get("FB_NUMERICS", "").strip().lower() == "native":
        return {}, "native (FB_NUMERICS=native)"
    if machine.lower() not in ("x86_64", "amd64"):
        return {}, f"native (a {machine or 'unknown'} CPU, not x86-64)"
    if flags is None:
        return {}, "native (no /proc/cpuinfo: the CPU's features are unknown)"
    if not flags.issuperset(_NEEDED_FLAGS):
        return {}, f"native (the CPU lacks {', '.join(sorted(_NEEDED_FLAGS - flags))})"
    if numpy_loaded:
        return {}, "native (numpy was imported before followbench)"
    add = {k: v for k, v in PORTABLE_ENV.items() if k not in env}
    other = sorted(k for k, v in PORTABLE_ENV.items() if k in env and env[k] != v)
    if other:
        return add, f"custom ({', '.join(other)} set by the user)"
    return add, "portable (x86-64 AVX2)"


def pin() -> str:
    """Set the variables of portable numerics where they apply (once per process) and return
    :func:`status`."""
    global _status
    if _status is None:
        import platform

        add, _status = plan(dict(os.environ), platform.machine(), _cpu_flags(), "numpy" in sys.modules)
        os.environ.update(add)
    return _status


def status() -> str:
    """``portable (x86-64 AVX2)``, ``custom (...)`` or ``native (why)``: how this process's
    numerical libraries choose their kernels."""
    return pin()

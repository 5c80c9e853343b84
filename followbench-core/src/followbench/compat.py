"""Compatibility modes: one switch that brings back every behaviour of the authors' release.

``compat`` is ``followbench`` (default: every parameter at its documented default, the
``paper`` metric profile) or ``released`` (the authors' release, MedlarTea/follow-bench, as far
as followbench models it). ``released`` selects, at once:

* every ``ParamSpec.released`` value the planner declares (goal variant, DWA velocity cost and
  window, DWA w/ Traj. colliding rollouts, SFM normalisation, ``avoid_target`` off, ...);
* every ``ParamSpec.released`` value the scenario declares: the released robot
  (``robot=released``: the fork's ``get_vel_range``), the released N_min of the paper's scenes
  (``n_min=released``), humans that stop at their goal (``after_last=stop``), the crowds drawn
  as the release's trial files are (``routes=released``), ...;
* the release's metric profile (``followbench-v1``);
* the release's simulator (``released-sim``: the fork's one-step-late sensing of the people and
  its freezing of a person on contact; docs/fidelity.md, "Simulator").

A component added later joins by declaring ``released=`` on its parameters; nothing here
names a planner or a scenario. Values the user gives explicitly (``-p key=value`` on the CLI,
``params``/``grid`` in a suite, ``--profile``, ``--simulator``) win over the compat values.

``fb run --compat released``, ``fb bench --compat released`` (or ``compat: released`` in a
suite) and ``fb evaluate --compat released`` (profile only) all resolve through
:func:`apply_compat`; the mode is recorded in every result row (``compat`` column, part of the
results-store key) and in the episode log header (``compat``). See docs/fidelity.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from followbench.errors import ParamError
from followbench.params import COMPAT_MODES, ParamSpec, compat_values

__all__ = [
    "COMPAT_MODES",
    "DEFAULT_COMPAT",
    "CompatParams",
    "apply_compat",
    "check_compat",
    "compat_profile",
    "compat_simulator",
]

DEFAULT_COMPAT = "followbench"


def check_compat(compat: str | None) -> str:
    """``compat`` checked (``None`` -> :data:`DEFAULT_COMPAT`); :class:`ParamError` otherwise."""
    if compat is None:
        return DEFAULT_COMPAT
    if compat not in COMPAT_MODES:
        raise ParamError(f"unknown compat mode {compat!r} (known: {', '.join(COMPAT_MODES)})")
    return compat


def compat_profile(compat: str | None) -> str:
    """The metric profile a compatibility mode selects: ``paper`` for ``followbench``, the
    release's ``followbench-v1`` for ``released``."""
    from followbench.metrics.profiles import DEFAULT_PROFILE, RELEASED_PROFILE

    return RELEASED_PROFILE if check_compat(compat) == "released" else DEFAULT_PROFILE


#: The simulator each compatibility mode runs when none is named (``--simulator`` wins).
COMPAT_SIMULATORS: dict[str, str] = {"followbench": "reference", "released": "released-sim"}


def compat_simulator(compat: str | None) -> str:
    """The registered simulator a compatibility mode selects: ``reference`` for ``followbench``,
    ``released-sim`` (the fork's sensing order and contact rule) for ``released``."""
    return COMPAT_SIMULATORS[check_compat(compat)]


@dataclass(frozen=True, slots=True)
class CompatParams:
    """The parameters and profile of one run after :func:`apply_compat` (not yet validated:
    the planner and scenario resolve them against their specs)."""

    compat: str
    planner_params: dict[str, Any]
    scenario_params: dict[str, Any]
    profile: str
    simulator: str = "reference"


def _specs(cls: Any, attr: str) -> tuple[ParamSpec, ...]:
    return tuple(getattr(cls, attr, ()) or ()) if cls is not None else ()


def apply_compat(
    compat: str | None,
    *,
    planner_cls: Any = None,
    scenario_cls: Any = None,
    planner_params: Mapping[str, Any] | None = None,
    scenario_params: Mapping[str, Any] | None = None,
    profile: str | None = None,
    simulator: str | None = None,
) -> CompatParams:
    """The planner and scenario parameters and the metric profile of a run in mode ``compat``.

    The compat values of the planner class (``params``) and the scenario class
    (``params_spec``) come first; ``planner_params`` / ``scenario_params`` (the user's explicit
    values) are applied on top, so they win. ``profile`` (the user's ``--profile``) wins over
    :func:`compat_profile`, and ``simulator`` (the user's ``--simulator``) over
    :func:`compat_simulator`.
    """
    mode = check_compat(compat)
    p = {**compat_values(_specs(planner_cls, "params"), mode), **dict(planner_params or {})}
    s = {**compat_values(_specs(scenario_cls, "params_spec"), mode), **dict(scenario_params or {})}
    return CompatParams(
        mode,
        p,
        s,
        profile if profile is not None else compat_profile(mode),
        simulator if simulator is not None else compat_simulator(mode),
    )

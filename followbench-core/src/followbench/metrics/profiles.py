"""Metric profiles: named sets of constants that fix each metric's semantics.

Three profiles (docs/metrics.md lists every difference beside each metric):

``paper`` (default)
    The paper's equations taken literally (Sec. II-B Table II, Sec. IV "Evaluation Protocol
    and Metrics"): ``N = N_max`` in every ratio and in the averages of velocity, acceleration
    and jerk (``(1/N) sum_{k=1..N}``, steps an early-terminated episode did not run add
    nothing), the executed velocity, ``a_k``/``j_k`` as the paper's differences with the
    boundary jerk zero, and a success needs the target in view again at the end (a loss still
    open when the episode ends fails the search: "the robot resumes tracking of the target
    within 0.5 N_min steps before the simulation terminates").
``followbench``
    Our definitions: ratios and averages over the steps the episode ran (comfort is not
    mixed with safety after an early end), a loss still open at the end but within the
    timeout is censored (no verdict).
``followbench-v1``
    The authors' released evaluator (MedlarTea/follow-bench, ``ir-sim/irsim/env/env_eval.py``
    ``EnvEval.eval``), quirks included: N_max in the ratios, means over the records (steps run),
    the executed (limited) velocity along the post-step heading, numpy ``diff`` with prepended
    samples, the target's radius for every human, "SPL" = search path length, SR = ASR x SSR.

Every constant is a JSON value; every result records its profile and constants.

Constants
---------
``personal_zone_m``          (lo, hi) m, open interval of the robot-target gap for TinTPerson.
                             Table II / Fig. 2 say 0.45-1.2 m (the Sec. IV equation prints 0.46).
``private_zone_m``           m; gap to another person below which TinPrivate counts.
``robot_radius``             ``circumradius`` (r_R = half the footprint diagonal, 0.445 m for the
                             paper's 0.70 x 0.55 m robot, the paper's formula) or ``footprint``
                             (exact rectangle-to-disk distance).
``human_radius``             ``human`` (each person's own radius) or ``target`` (the released code
                             subtracts the *target's* radius for every human).
``target_radius_m``          m, or ``None`` to read it from the log header (default 0.3 m).
``ratio_denominator``        ``steps`` (the steps the episode ran) or ``n_max`` (N_max even after an
                             early termination: the paper's N = N_max and the released code).
``average_denominator``      the averages of velocity, acceleration and jerk: ``steps`` (mean over the
                             steps run) or ``n_max`` (the sum over the steps run divided by N_max).
``velocity_source``          ``executed`` (``robot_vel``: what the robot did after its limits) or ``cmd``
                             (the planner's command, before the limits).
``velocity_heading``         direction of the velocity vector of step k: ``chord`` (the step's chord,
                             exact for an arc) or ``post_step`` (the heading after the step, the
                             released recorder's ``diff_to_omni(theta_k, v_k)``).
``derivatives``              ``paper`` (a_k, j_k as Sec. IV, boundary jerk zero) or ``v1`` (numpy diff
                             with prepended samples, as the released code).
``spl``                      ``success_weighted`` (our SPL) or ``search_path_length`` (released "SPL").
``angle_deviation``          whether the angle-deviation metric is defined in the profile.
``target_collision_as``      ``target`` (counted on its own) or ``obstacle`` (released code).
``fail_terminations``        termination reasons that fail SR besides collisions and failed searches.
``require_visible_at_end``   a loss still open at the end of the episode fails the search even when
                             it is shorter than the timeout (the paper's success definition).
``heading_speed_threshold_mps``  target heading = atan2 of its velocity, held below this speed.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from followbench.errors import ParamError, UnknownNameError
from followbench.metrics.base import MetricContext

if TYPE_CHECKING:  # pragma: no cover
    from followbench.episode import EpisodeLog

DEFAULT_PROFILE = "paper"

PROFILES: dict[str, dict[str, Any]] = {
    "paper": {
        "personal_zone_m": [0.45, 1.2],
        "private_zone_m": 0.45,
        "robot_radius": "circumradius",
        "human_radius": "human",
        "target_radius_m": None,
        "ratio_denominator": "n_max",
        "average_denominator": "n_max",
        "velocity_source": "executed",
        "velocity_heading": "chord",
        "derivatives": "paper",
        "spl": "success_weighted",
        "angle_deviation": True,
        "target_collision_as": "target",
        "fail_terminations": ["lost", "planner_error", "timeout"],
        "require_visible_at_end": True,
        "heading_speed_threshold_mps": 0.01,
    },
    "followbench": {
        "personal_zone_m": [0.45, 1.2],
        "private_zone_m": 0.45,
        "robot_radius": "circumradius",
        "human_radius": "human",
        "target_radius_m": None,
        "ratio_denominator": "steps",
        "average_denominator": "steps",
        "velocity_source": "executed",
        "velocity_heading": "chord",
        "derivatives": "paper",
        "spl": "success_weighted",
        "angle_deviation": True,
        "target_collision_as": "target",
        "fail_terminations": ["lost", "planner_error", "timeout"],
        "require_visible_at_end": False,
        "heading_speed_threshold_mps": 0.01,
    },
    "followbench-v1": {
        "personal_zone_m": [0.45, 1.2],
        "private_zone_m": 0.45,
        "robot_radius": "circumradius",
        "human_radius": "target",
        "target_radius_m": 0.3,
        "ratio_denominator": "n_max",
        "average_denominator": "steps",
        "velocity_source": "executed",
        "velocity_heading": "post_step",
        "derivatives": "v1",
        "spl": "search_path_length",
        "angle_deviation": False,
        "target_collision_as": "obstacle",
        "fail_terminations": [],
        "require_visible_at_end": False,
        "heading_speed_threshold_mps": 0.01,
    },
}

#: The metric profile that reproduces the authors' released evaluator (``compat=released``).
RELEASED_PROFILE = "followbench-v1"

_CHOICES: dict[str, tuple[Any, ...]] = {
    "robot_radius": ("circumradius", "footprint"),
    "human_radius": ("human", "target"),
    "ratio_denominator": ("steps", "n_max"),
    "average_denominator": ("steps", "n_max"),
    "velocity_source": ("executed", "cmd"),
    "velocity_heading": ("chord", "post_step"),
    "derivatives": ("paper", "v1"),
    "spl": ("success_weighted", "search_path_length"),
    "target_collision_as": ("target", "obstacle"),
}


def profile_names() -> list[str]:
    return list(PROFILES)


def profile_constants(profile: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The constants of ``profile`` with ``overrides`` applied and checked.

    Raises :class:`UnknownNameError` for an unknown profile and :class:`ParamError` for an
    unknown constant or a value it does not allow.
    """
    if profile not in PROFILES:
        raise UnknownNameError(f"unknown metric profile {profile!r} (known: {', '.join(PROFILES)})")
    out = copy.deepcopy(PROFILES[profile])
    for key, value in (overrides or {}).items():
        if key not in out:
            raise ParamError(f"metric profile {profile!r}: unknown constant {key!r} (known: {', '.join(sorted(out))})")
        if key in _CHOICES and value not in _CHOICES[key]:
            raise ParamError(
                f"metric profile {profile!r}: constant {key!r} must be one of "
                f"{', '.join(map(str, _CHOICES[key]))}, got {value!r}"
            )
        out[key] = value
    lo, hi = (float(v) for v in out["personal_zone_m"])
    if not (0.0 <= lo < hi):
        raise ParamError(
            f"metric profile {profile!r}: constant 'personal_zone_m' must be (lo, hi) with "
            f"0 <= lo < hi, got {out['personal_zone_m']!r}"
        )
    out["personal_zone_m"] = [lo, hi]
    return out


def protocol_steps(n_min_steps: int | None, n_humans: int) -> tuple[int | None, int | None]:
    """(N_max, search timeout) from N_min (paper Sec. III-D, released ``*_diff.py``):
    N_max = 2 N_min with humans, N_min without; timeout = ``int(0.5 N_min)``."""
    if n_min_steps is None:
        return None, None
    n_max = 2 * n_min_steps if n_humans > 0 else n_min_steps
    return n_max, int(0.5 * n_min_steps)


def make_context(
    log: EpisodeLog,
    profile: str = DEFAULT_PROFILE,
    *,
    n_min_steps: int | None = None,
    constants: Mapping[str, Any] | None = None,
) -> MetricContext:
    """Build the :class:`MetricContext` for ``log``.

    N_min is ``n_min_steps`` when given, else ``header["n_min_steps"]``. N_max is
    ``header["max_steps"]`` when N_min comes from the header and the header has it,
    otherwise it follows the protocol rule from N_min (an explicit ``n_min_steps``
    overrides the header's N_max too, since that was derived from the header's N_min).
    Without any N_min, N_max is ``header["max_steps"]`` when present and the timeout is
    unknown. A real-robot log (``header["source"] == "real"``) without ``max_steps`` has
    N_max = its recorded steps: the trial is the recording, not a protocol run of 2 N_min.
    """
    consts = profile_constants(profile, constants)
    n_humans = int(log.humans_ids.shape[0])
    header_n_min = log.header.get("n_min_steps")
    if n_min_steps is not None:
        if int(n_min_steps) < 1:
            raise ParamError(f"n_min_steps must be a positive integer, got {n_min_steps!r}")
        n_min = int(n_min_steps)
        n_max, timeout = protocol_steps(n_min, n_humans)
    elif header_n_min is not None:
        n_min = int(header_n_min)
        n_max, timeout = protocol_steps(n_min, n_humans)
        if log.header.get("max_steps") is not None:
            n_max = int(log.header["max_steps"])
    else:
        n_min, timeout = None, None
        n_max = int(log.header["max_steps"]) if log.header.get("max_steps") is not None else None
    if log.header.get("source") == "real" and log.header.get("max_steps") is None:
        # a real-robot trial is its recording: N = the steps recorded (no protocol N_max)
        n_max = log.n_steps
    return MetricContext(
        profile=profile, constants=consts, n_min_steps=n_min, max_steps=n_max, search_timeout_steps=timeout
    )

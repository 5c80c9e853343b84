"""Exceptions with one-line, user-facing messages.

Every error a user can cause (a bad name, parameter, file or world) is a
:class:`FollowbenchError`. The CLI prints ``error: <message>`` and exits with code 2;
it never shows a traceback for these.
"""

from __future__ import annotations


class FollowbenchError(Exception):
    """Base class: ``str(err)`` is a complete one-line message for the user."""

    exit_code = 2


class UnknownNameError(FollowbenchError, KeyError):
    """A planner, scenario, metric, crowd model or simulator name that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class AmbiguousNameError(FollowbenchError):
    """Two plugins provide the same name; resolve it as ``dist:name``."""


class ParamError(FollowbenchError, ValueError):
    """A parameter that is unknown, of the wrong type or out of range."""


class WorldSpecError(FollowbenchError, ValueError):
    """A world that cannot be simulated (self-intersecting polygon, person inside an
    obstacle, NaN, ...). The message names the object."""


class LogFormatError(FollowbenchError, ValueError):
    """An episode log or real-robot log that cannot be read. The message names the field
    (and the row, where there is one)."""


class PluginError(FollowbenchError):
    """A plugin failed to load or to register (raised only with ``FB_STRICT_PLUGINS=1``
    or when the failed plugin's contribution is asked for)."""


class PlannerContractError(FollowbenchError, AssertionError):
    """Raised by :mod:`followbench.testing` when a planner breaks the contract."""

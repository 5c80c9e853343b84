"""Plugin discovery and the name registry.

Discovery (on first :func:`get_registry` call, never at import):

1. every entry point of the ``followbench`` group is a plugin, named by the entry
   point; ``FB_DISABLE_PLUGINS=a,b`` skips plugins by that name;
2. each entry point is loaded in its own ``try`` and registered with a pluggy
   ``PluginManager`` (which validates its hook implementations against the specs);
3. each plugin's implementation of each ``followbench_register_*`` hook is called in
   its own ``try``, with a registrar bound to that plugin; what a failing hook
   registered is discarded.

A plugin that fails at any stage, whatever it raises (``sys.exit()`` and
``KeyboardInterrupt`` included, unless this process really is interrupted), is recorded as
``failed`` with its error and everything else keeps working; ``FB_STRICT_PLUGINS=1``
re-raises instead. Whatever a plugin prints while it is imported or registers goes to
stderr. Registered targets are lazy ``"module:attr"`` strings, imported when first used
and checked then (a planner's ``params`` must be ``ParamSpec`` objects, ...): a malformed
one is an error for that entry alone (``fb list`` shows it ``failed``).
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as md
import importlib.util
import os
import re
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Literal

import pluggy

from followbench.errors import AmbiguousNameError, PluginError, UnknownNameError
from followbench.guard import is_user_interrupt, stdout_to_stderr
from followbench.plugins import hookspecs

Kind = Literal["planner", "scenario", "metric", "crowd_model", "simulator"]
KINDS: tuple[Kind, ...] = ("planner", "scenario", "metric", "crowd_model", "simulator")
_HOOK_OF_KIND: dict[Kind, str] = {
    "planner": "followbench_register_planners",
    "scenario": "followbench_register_scenarios",
    "metric": "followbench_register_metrics",
    "crowd_model": "followbench_register_crowd_models",
    "simulator": "followbench_register_simulators",
}
_KIND_LABEL: dict[Kind, str] = {
    "planner": "planner",
    "scenario": "scenario",
    "metric": "metric",
    "crowd_model": "crowd model",
    "simulator": "simulator",
}
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_VERSIONED = re.compile(r"^(?P<base>.+)-v(?P<version>\d+)$")


@dataclass(slots=True)
class PluginRecord:
    """One discovered plugin (entry point)."""

    name: str
    module: str
    dist: str
    version: str
    status: Literal["loaded", "failed", "disabled"] = "loaded"
    error: str | None = None
    contributions: dict[str, list[str]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "module": self.module,
            "dist": self.dist,
            "version": self.version,
            "status": self.status,
            "error": self.error,
            "contributions": self.contributions,
        }


@dataclass(slots=True)
class Entry:
    """A registered contribution: a lazy target plus who provides it."""

    kind: Kind
    name: str
    target: str | Any
    summary: str
    plugin: str
    dist: str
    dist_version: str
    #: Top-level modules the target needs beyond its distribution's own dependencies (an
    #: optional extra such as torch), and the one-line command that installs them.
    requires: tuple[str, ...] = ()
    install_hint: str = ""
    _loaded: Any = None

    def missing(self) -> list[str]:
        """The required modules that are not installed (checked without importing them)."""
        out = []
        for mod in self.requires:
            try:
                found = importlib.util.find_spec(mod) is not None
            except (ImportError, ValueError):
                found = False
            if not found:
                out.append(mod)
        return out

    def unavailable_reason(self) -> str | None:
        """``None`` when the target can load; else one line: what is missing and how to install it."""
        missing = self.missing()
        if not missing:
            return None
        hint = f": {self.install_hint}" if self.install_hint else ""
        return f"{_KIND_LABEL[self.kind]} {self.name!r} needs {', '.join(missing)}, which is not installed{hint}"

    def load(self) -> Any:
        """Import and return the target (cached)."""
        if self._loaded is not None:
            return self._loaded
        reason = self.unavailable_reason()
        if reason is not None:
            raise PluginError(reason)
        if not isinstance(self.target, str):
            self._loaded = self.target
            return self._loaded
        module_name, _, attr = self.target.partition(":")
        try:
            with stdout_to_stderr():
                obj: Any = importlib.import_module(module_name)
                for part in attr.split(".") if attr else ():
                    obj = getattr(obj, part)
        except BaseException as exc:
            if is_user_interrupt(exc):
                raise
            raise PluginError(
                f"{_KIND_LABEL[self.kind]} {self.name!r} from {self.dist}: cannot load "
                f"{self.target!r} ({_describe(exc)})"
            ) from None
        problem = _malformed(self.kind, obj)
        if problem is not None:
            raise PluginError(f"{_KIND_LABEL[self.kind]} {self.name!r} from {self.dist}: {self.target!r} {problem}")
        self._loaded = obj
        return obj

    def as_dict(self) -> dict[str, Any]:
        target = self.target if isinstance(self.target, str) else repr(self.target)
        return {
            "kind": self.kind,
            "name": self.name,
            "summary": self.summary,
            "plugin": self.plugin,
            "dist": self.dist,
            "version": self.dist_version,
            "target": target,
            "requires": list(self.requires),
        }


class KindRegistrar:
    """What a ``followbench_register_*`` hook receives: ``register(name, target, summary=)``."""

    def __init__(self, kind: Kind, plugin: PluginRecord) -> None:
        self.kind = kind
        self.plugin = plugin
        self.pending: list[Entry] = []

    def register(
        self,
        name: str,
        target: str | Any,
        *,
        summary: str = "",
        requires: tuple[str, ...] | list[str] = (),
        install_hint: str = "",
    ) -> None:
        """Register ``target`` (a ``"module:attr"`` string, or the object itself) as ``name``.

        ``requires`` names top-level modules the target needs that its distribution does
        not install by default (an optional extra); while one is missing the entry is listed
        as ``unavailable`` with ``install_hint`` and loading it raises a one-line error."""
        if not isinstance(name, str) or not _NAME_RE.match(name) or ":" in name:
            raise ValueError(f"invalid {_KIND_LABEL[self.kind]} name {name!r} (letters, digits, '-', '_', '.')")
        if isinstance(target, str) and ":" not in target:
            raise ValueError(f"{_KIND_LABEL[self.kind]} {name!r}: target must be 'module:attr', got {target!r}")
        if any(e.name == name for e in self.pending):
            raise ValueError(f"{_KIND_LABEL[self.kind]} {name!r} registered twice by plugin {self.plugin.name!r}")
        summary = " ".join(str(summary).split())
        if isinstance(requires, str) or not all(isinstance(m, str) and m for m in requires):
            raise ValueError(f"{_KIND_LABEL[self.kind]} {name!r}: requires must be a list of module names")
        self.pending.append(
            Entry(
                kind=self.kind,
                name=name,
                target=target,
                summary=summary,
                plugin=self.plugin.name,
                dist=self.plugin.dist,
                dist_version=self.plugin.version,
                requires=tuple(requires),
                install_hint=" ".join(str(install_hint).split()),
            )
        )


class Registry:
    """All plugins and their contributions, by kind and name."""

    def __init__(self) -> None:
        self.plugins: list[PluginRecord] = []
        self.entries: dict[Kind, list[Entry]] = {k: [] for k in KINDS}

    # ------------------------------------------------------------------ building
    def add_plugin(self, record: PluginRecord, module: ModuleType | Any, strict: bool = False) -> None:
        """Register a loaded plugin module with pluggy and collect its contributions."""
        pm = pluggy.PluginManager(hookspecs.PROJECT)
        pm.add_hookspecs(hookspecs)
        try:
            pm.register(module, name=record.name)
            pm.check_pending()
        except BaseException as exc:
            if is_user_interrupt(exc):
                raise
            self._fail(record, exc, strict)
            return
        collected: list[Entry] = []
        for kind in KINDS:
            caller = getattr(pm.hook, _HOOK_OF_KIND[kind])
            for impl in caller.get_hookimpls():
                registrar = KindRegistrar(kind, record)
                try:
                    with stdout_to_stderr():
                        impl.function(registry=registrar)
                except BaseException as exc:
                    if is_user_interrupt(exc):
                        raise
                    self._fail(record, exc, strict, hook=_HOOK_OF_KIND[kind])
                    return
                collected.extend(registrar.pending)
        self.plugins.append(record)
        for e in collected:
            self.entries[e.kind].append(e)
            record.contributions.setdefault(e.kind, []).append(e.name)

    def _fail(self, record: PluginRecord, exc: BaseException, strict: bool, hook: str | None = None) -> None:
        where = f" in {hook}" if hook else ""
        record.status = "failed"
        record.error = _describe(exc, where)
        record.contributions = {}
        self.plugins.append(record)
        if strict:
            raise PluginError(f"plugin {record.name!r} ({record.dist}) failed: {record.error}") from exc

    # ------------------------------------------------------------------ queries
    def entries_of(self, kind: Kind) -> list[Entry]:
        return sorted(self.entries[kind], key=lambda e: (e.name, e.dist))

    def names(self, kind: Kind) -> list[str]:
        return sorted({e.name for e in self.entries[kind]})

    def failed_plugins(self) -> list[PluginRecord]:
        return [p for p in self.plugins if p.status == "failed"]

    def get(self, kind: Kind, name: str) -> Entry:
        """Resolve ``name`` (or ``dist:name``) to one entry.

        A bare scenario-style name (``corridor``) resolves to its latest version
        (``corridor-v2`` over ``corridor-v1``). Raises :class:`UnknownNameError` with
        close-match suggestions (and failed plugins that may have provided it) or
        :class:`AmbiguousNameError` listing the providers.
        """
        label = _KIND_LABEL[kind]
        if not isinstance(name, str) or not name.strip():
            raise UnknownNameError(f"{label} name must be a non-empty string, got {name!r}")
        name = name.strip()
        provider: str | None = None
        if ":" in name:
            provider, _, name = name.partition(":")
        pool = self.entries[kind]
        if provider is not None:
            pool = [e for e in pool if _same_dist(e.dist, provider) or e.plugin == provider]
            if not pool:
                raise UnknownNameError(
                    f"unknown provider {provider!r} for {label} {name!r} "
                    f"(providers: {', '.join(sorted({e.dist for e in self.entries[kind]}))})"
                )
        matches = [e for e in pool if e.name == name]
        if not matches:
            versions = []
            for e in pool:
                m = _VERSIONED.match(e.name)
                if m and m.group("base") == name:
                    versions.append((int(m.group("version")), e))
            if versions:
                top = max(v for v, _ in versions)
                matches = [e for v, e in versions if v == top]
        if len(matches) == 1:
            return matches[0]
        if len(matches) > 1:
            providers = ", ".join(f"{e.dist} {e.dist_version}" for e in matches)
            options = " or ".join(f"{e.dist}:{e.name}" for e in matches)
            raise AmbiguousNameError(
                f"{label} {name!r} is provided by more than one plugin ({providers}); choose one as {options}"
            )
        raise UnknownNameError(self._unknown_message(kind, name))

    def _unknown_message(self, kind: Kind, name: str) -> str:
        label = _KIND_LABEL[kind]
        known = self.names(kind)
        bases = sorted({m.group("base") for n in known if (m := _VERSIONED.match(n))})
        candidates = sorted(set(known) | set(bases))
        close = difflib.get_close_matches(name, candidates, n=4, cutoff=0.6)
        # 'corridor' stands for its versions: do not also suggest 'corridor-v1'
        close = [c for c in close if not ((m := _VERSIONED.match(c)) and m.group("base") in close)][:3]
        msg = f"unknown {label} {name!r}"
        if close:
            msg += f"; did you mean {' or '.join(repr(c) for c in close)}?"
        else:
            msg += f" (known: {', '.join(known) if known else 'none'})"
        failed = self.failed_plugins()
        if failed:
            likely = [p for p in failed if _related(name, p)]
            shown = likely or failed
            what = "which may have provided it" if likely else "one of which may have provided it"
            listing = "; ".join(f"{p.name} ({p.dist}): {p.error}" for p in shown)
            msg += f" [plugin(s) failed to load, {what}: {listing}]"
        return msg

    def load(self, kind: Kind, name: str) -> Any:
        return self.get(kind, name).load()


def _describe(exc: BaseException, where: str = "") -> str:
    """One line: the exception's type (and where) and message, whatever its ``__str__`` does."""
    try:
        text = str(exc)
    except Exception:  # noqa: BLE001
        text = "<unprintable>"
    if isinstance(exc, SystemExit):
        text = f"the plugin called sys.exit({text})" if text else "the plugin called sys.exit()"
    line = " ".join(f"{type(exc).__name__}{where}: {text}".split()).rstrip(": ")
    return line if len(line) <= 300 else line[:297] + "..."


def _specs_problem(value: Any, attr: str) -> str | None:
    if value is None:
        return None
    from followbench.params import ParamSpec

    if not isinstance(value, (tuple, list)):
        return f"has {attr} of type {type(value).__name__}, expected a tuple of followbench.params.ParamSpec"
    for i, spec in enumerate(value):
        if not isinstance(spec, ParamSpec):
            return f"has {attr}[{i}] of type {type(spec).__name__}, expected followbench.params.ParamSpec"
    names = [spec.name for spec in value]
    if len(set(names)) != len(names):
        return f"declares a parameter twice in {attr}"
    return None


def _malformed(kind: Kind, obj: Any) -> str | None:
    """Why a loaded target cannot serve as a ``kind`` (None when it can)."""
    if not callable(obj):
        return f"is a {type(obj).__name__}, not a class or factory"
    for attr in ("params", "params_spec"):
        try:
            value = getattr(obj, attr, None)
        except Exception as exc:  # noqa: BLE001 - a property that raises
            return f"cannot read {attr} ({_describe(exc)})"
        if (kind == "planner" and attr == "params_spec") or (kind == "scenario" and attr == "params"):
            continue
        problem = _specs_problem(value, attr)
        if problem is not None:
            return problem
    if kind == "scenario" and not callable(getattr(obj, "build", None)):
        return "has no build(params, rng) method"
    return None


def _same_dist(a: str, b: str) -> bool:
    norm = lambda s: re.sub(r"[-_.]+", "-", s).lower()  # noqa: E731
    return norm(a) == norm(b)


def _related(name: str, plugin: PluginRecord) -> bool:
    n = name.lower()
    return n in plugin.name.lower() or n in plugin.dist.lower() or plugin.name.lower() in n


# ---------------------------------------------------------------------- discovery

_lock = threading.Lock()
_registry: Registry | None = None


def _env_list(var: str) -> set[str]:
    return {s.strip() for s in os.environ.get(var, "").split(",") if s.strip()}


def discover(
    entry_points: Iterable[md.EntryPoint] | None = None,
    *,
    strict: bool | None = None,
    disabled: Iterable[str] | None = None,
) -> Registry:
    """Build a registry from the ``followbench`` entry points (or the ones given)."""
    strict = os.environ.get("FB_STRICT_PLUGINS", "") not in ("", "0") if strict is None else strict
    disabled_set = _env_list("FB_DISABLE_PLUGINS") if disabled is None else set(disabled)
    eps = list(md.entry_points(group=hookspecs.PROJECT)) if entry_points is None else list(entry_points)
    reg = Registry()
    seen: set[tuple[str, str]] = set()
    for ep in sorted(eps, key=lambda e: (e.name != "core", e.name)):
        dist = getattr(ep, "dist", None)
        try:
            dist_name = str(dist.metadata["Name"] or "unknown") if dist is not None else "unknown"
            dist_version = str(dist.version or "unknown") if dist is not None else "unknown"
        except Exception:  # noqa: BLE001 - a broken METADATA file
            dist_name, dist_version = "unknown", "unknown"
        if (ep.name, dist_name) in seen:  # the same dist on sys.path twice
            continue
        seen.add((ep.name, dist_name))
        record = PluginRecord(name=ep.name, module=ep.value, dist=dist_name, version=dist_version)
        if ep.name in disabled_set:
            record.status = "disabled"
            reg.plugins.append(record)
            continue
        try:
            with stdout_to_stderr():
                module = ep.load()
        except BaseException as exc:
            if is_user_interrupt(exc):
                raise
            reg._fail(record, exc, strict)
            continue
        reg.add_plugin(record, module, strict)
    return reg


def get_registry() -> Registry:
    """The process-wide registry (discovered once, thread-safe)."""
    global _registry
    with _lock:
        if _registry is None:
            _registry = discover()
        return _registry


def reset_registry() -> None:
    global _registry
    with _lock:
        _registry = None


def set_registry(registry: Registry | None) -> None:
    """Install a registry (tests, embedding)."""
    global _registry
    with _lock:
        _registry = registry


def register_object(
    kind: Kind,
    name: str,
    obj: Any,
    *,
    summary: str = "",
    plugin: str = "runtime",
    dist: str = "runtime",
    version: str = "0",
) -> None:
    """Register an object at runtime (notebooks, tests) without an entry point."""
    reg = get_registry()
    record = next((p for p in reg.plugins if p.name == plugin and p.dist == dist), None)
    if record is None:
        record = PluginRecord(name=plugin, module="<runtime>", dist=dist, version=version)
        reg.plugins.append(record)
    registrar = KindRegistrar(kind, record)
    registrar.register(name, obj, summary=summary)
    reg.entries[kind].extend(registrar.pending)
    record.contributions.setdefault(kind, []).append(name)


Factory = Callable[..., Any]

"""Plugin discovery: lazy, isolated failures, strict mode, disabling, name resolution."""

from __future__ import annotations

import subprocess
import sys

import pytest

from followbench.errors import AmbiguousNameError, PluginError, UnknownNameError
from followbench.plugins import registry as registry_mod

from .conftest import BROKEN_HOOK, BROKEN_IMPORT, GOOD_PLUGIN


def test_import_followbench_discovers_nothing() -> None:
    code = (
        "import sys, followbench, followbench.types, followbench.cli.main; "
        "import followbench.plugins.registry as r; "
        "assert r._registry is None; "
        "assert not [m for m in sys.modules if m.startswith(('followbench_', 'followbench.sim'))], "
        "sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_good_and_broken_plugins(fake_site) -> None:
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": GOOD_PLUGIN})
    fake_site("fb-broken", "0.1", {"broken": "fb_broken_plugin"}, {"fb_broken_plugin": BROKEN_IMPORT})
    fake_site("fb-broken-hook", "0.2", {"brokenhook": "fb_broken_hook"}, {"fb_broken_hook": BROKEN_HOOK})
    reg = registry_mod.get_registry()
    status = {p.name: p for p in reg.plugins}
    assert status["good"].status == "loaded"
    assert status["good"].dist == "fb-good" and status["good"].version == "1.2.0"
    assert status["broken"].status == "failed"
    assert status["broken"].error == "ImportError: this plugin is broken on purpose"
    assert status["brokenhook"].status == "failed"
    assert status["brokenhook"].error == "RuntimeError in followbench_register_planners: hook exploded"
    # what the failing hook registered before raising is discarded
    assert "halfway" not in reg.names("planner")
    entry = reg.get("planner", "straight")
    assert entry.dist == "fb-good" and entry.summary == "drives straight"
    assert entry.load().__name__ == "Straight"


def test_strict_mode_reraises(fake_site, monkeypatch) -> None:
    fake_site("fb-broken", "0.1", {"broken": "fb_broken_plugin"}, {"fb_broken_plugin": BROKEN_IMPORT})
    monkeypatch.setenv("FB_STRICT_PLUGINS", "1")
    with pytest.raises(PluginError, match=r"plugin 'broken' \(fb-broken\) failed: ImportError: this plugin is broken"):
        registry_mod.get_registry()


def test_disable_plugins(fake_site, monkeypatch) -> None:
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": GOOD_PLUGIN})
    monkeypatch.setenv("FB_DISABLE_PLUGINS", "good, other")
    reg = registry_mod.get_registry()
    assert {p.name: p.status for p in reg.plugins}["good"] == "disabled"
    assert "straight" not in reg.names("planner")


def test_unknown_name_suggests_and_mentions_failed_plugin(fake_site) -> None:
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": GOOD_PLUGIN})
    fake_site("followbench-fancy", "0.1", {"fancy": "fb_broken_plugin"}, {"fb_broken_plugin": BROKEN_IMPORT})
    reg = registry_mod.get_registry()
    with pytest.raises(UnknownNameError) as err:
        reg.get("planner", "straigt")
    assert str(err.value).startswith("unknown planner 'straigt'; did you mean 'straight'?")
    with pytest.raises(UnknownNameError) as err:
        reg.get("planner", "fancy")
    assert str(err.value) == (
        "unknown planner 'fancy' (known: straight) [plugin(s) failed to load, which may have "
        "provided it: fancy (followbench-fancy): ImportError: this plugin is broken on purpose]"
    )


def test_two_providers_are_ambiguous_and_resolvable(fake_site) -> None:
    other = GOOD_PLUGIN.replace("fb_good_plugin:Straight", "fb_other_plugin:Straight")
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": GOOD_PLUGIN})
    fake_site("fb-other", "3.0", {"other": "fb_other_plugin"}, {"fb_other_plugin": other})
    reg = registry_mod.get_registry()
    with pytest.raises(AmbiguousNameError) as err:
        reg.get("planner", "straight")
    assert str(err.value) == (
        "planner 'straight' is provided by more than one plugin (fb-good 1.2.0, fb-other 3.0); "
        "choose one as fb-good:straight or fb-other:straight"
    )
    assert reg.get("planner", "fb-other:straight").dist == "fb-other"
    assert reg.get("planner", "fb_good:straight").dist == "fb-good"


def test_versioned_names_resolve_to_latest() -> None:
    reg = registry_mod.Registry()
    rec = registry_mod.PluginRecord(name="x", module="m", dist="d", version="1")
    r = registry_mod.KindRegistrar("scenario", rec)
    r.register("corridor-v1", "m:A")
    r.register("corridor-v2", "m:B")
    reg.entries["scenario"].extend(r.pending)
    assert reg.get("scenario", "corridor").name == "corridor-v2"
    assert reg.get("scenario", "corridor-v1").name == "corridor-v1"
    with pytest.raises(UnknownNameError, match=r"did you mean 'corridor'"):
        reg.get("scenario", "coridor")


def test_registrar_rejects_bad_names() -> None:
    rec = registry_mod.PluginRecord(name="x", module="m", dist="d", version="1")
    r = registry_mod.KindRegistrar("planner", rec)
    with pytest.raises(ValueError, match="invalid planner name 'a b'"):
        r.register("a b", "m:A")
    with pytest.raises(ValueError, match="target must be 'module:attr'"):
        r.register("ab", "m.A")


def test_lazy_target_import_error_is_clear(fake_site) -> None:
    bad = GOOD_PLUGIN.replace("fb_good_plugin:Straight", "fb_good_plugin:Missing")
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": bad})
    reg = registry_mod.get_registry()
    with pytest.raises(PluginError, match=r"planner 'straight' from fb-good: cannot load 'fb_good_plugin:Missing'"):
        reg.get("planner", "straight").load()


def test_an_entry_whose_optional_dependency_is_missing_is_unavailable_with_its_install_hint(fake_site) -> None:
    extra = GOOD_PLUGIN.replace(
        'registry.register("straight", "fb_good_plugin:Straight"',
        'registry.register("needs", "fb_good_plugin:Straight", requires=["fb_module_that_is_not_installed"], '
        'install_hint="pip install fb-good[extra]")\n'
        '    registry.register("straight", "fb_good_plugin:Straight"',
    )
    assert extra != GOOD_PLUGIN
    fake_site("fb-good", "1.2.0", {"good": "fb_good_plugin"}, {"fb_good_plugin": extra})
    reg = registry_mod.get_registry()
    needs, straight = reg.get("planner", "needs"), reg.get("planner", "straight")
    assert needs.missing() == ["fb_module_that_is_not_installed"] and straight.unavailable_reason() is None
    message = (
        "planner 'needs' needs fb_module_that_is_not_installed, which is not installed: pip install fb-good[extra]"
    )
    assert needs.unavailable_reason() == message
    with pytest.raises(PluginError) as err:
        needs.load()
    assert str(err.value) == message
    assert straight.load().name == "straight"
    with pytest.raises(ValueError, match="requires must be a list of module names"):
        registry_mod.KindRegistrar("planner", reg.plugins[0]).register("x", "m:A", requires="torch")

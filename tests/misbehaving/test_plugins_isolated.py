"""Class 6: plugins are isolated whatever they do at import or in their hooks, exiting
the interpreter included; a registered object that is malformed is listed as failed.

Class 8 (plugins): what a plugin prints goes to stderr, so ``--json`` always parses.
Each case runs ``fb`` in a subprocess with the plugins installed beside the good one.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import fb, write_fake_dist

GOOD = """
from followbench.plugins import hookimpl

@hookimpl
def followbench_register_planners(registry):
    registry.register("iso-good", "fb_misbehaving.planners:Steady", summary="fine")
"""

# plugin entry point name -> module source
PLUGINS = {
    "exit_import": "import sys\nsys.exit(3)\n",
    "interrupt_import": "raise KeyboardInterrupt\n",
    "print_import": """
        import ctypes, os
        print("ISO-PRINT at import")
        os.write(1, b"ISO-FD1 at import\\n")
        ctypes.CDLL(None).printf(b"ISO-PRINTF at import\\n")
        from followbench.plugins import hookimpl

        @hookimpl
        def followbench_register_planners(registry):
            print("ISO-PRINT in the hook")
            registry.register("iso-printer", "fb_misbehaving.planners:Steady", summary="prints")
    """,
    "exit_hook": """
        from followbench.plugins import hookimpl

        @hookimpl
        def followbench_register_planners(registry):
            raise SystemExit("bye")
    """,
    "base_hook": """
        from followbench.plugins import hookimpl

        class Odd(BaseException):
            pass

        @hookimpl
        def followbench_register_scenarios(registry):
            raise Odd("odd")
    """,
    "malformed": """
        from followbench.plugins import hookimpl
        from followbench.types import Command

        class IntParams:
            params = 5
            def reset(self, context, rng): pass
            def plan(self, obs): return Command(v=0.0, w=0.0)

        class TextParams(IntParams):
            params = ("speed",)

        class RaisingParams(IntParams):
            @property
            def params(self):
                raise RuntimeError("no")

        NOT_CALLABLE = 42

        @hookimpl
        def followbench_register_planners(registry):
            registry.register("iso-int-params", "fb_iso_malformed:IntParams", summary="params = 5")
            registry.register("iso-text-params", "fb_iso_malformed:TextParams", summary="params of strings")
            registry.register("iso-not-callable", "fb_iso_malformed:NOT_CALLABLE", summary="not a class")
            registry.register("iso-exits-on-load", "fb_iso_exits:Planner", summary="sys.exit when imported")
    """,
    "exits": "import sys\nsys.exit(9)\n",
}


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("iso-site")
    write_fake_dist(root, "fb-iso-good", {"fb_iso_good": GOOD}, {"iso_good": "fb_iso_good"})
    for name, source in PLUGINS.items():
        if name == "exits":  # imported only when the malformed plugin's entry is loaded
            (root / "fb_iso_exits.py").write_text(source)
            continue
        module = f"fb_iso_{name}"
        write_fake_dist(root, f"fb-iso-{name.replace('_', '-')}", {module: source}, {f"iso_{name}": module})
    return root


def test_list_plugins_lists_every_misbehaving_plugin_as_failed(site: Path) -> None:
    res = fb("list", "plugins", "--json", paths=(site,))
    assert res.returncode == 0, res.stderr
    rows = {r["name"]: r for r in json.loads(res.stdout)}  # stdout parses: the prints went to stderr
    assert rows["iso_good"]["status"] == "loaded" and rows["iso_print_import"]["status"] == "loaded"
    assert rows["iso_exit_import"]["status"] == "failed"
    assert rows["iso_exit_import"]["error"] == "SystemExit: the plugin called sys.exit(3)"
    assert rows["iso_interrupt_import"]["status"] == "failed"
    assert rows["iso_interrupt_import"]["error"].startswith("KeyboardInterrupt")
    assert (
        rows["iso_exit_hook"]["error"] == "SystemExit in followbench_register_planners: the plugin called sys.exit(bye)"
    )
    assert rows["iso_base_hook"]["error"] == "Odd in followbench_register_scenarios: odd"
    for text in ("ISO-PRINT at import", "ISO-FD1 at import", "ISO-PRINTF at import", "ISO-PRINT in the hook"):
        assert text in res.stderr and text not in res.stdout


def test_list_planners_shows_malformed_entries_failed_and_the_rest_ok(site: Path) -> None:
    res = fb("list", "planners", "--json", paths=(site,))
    assert res.returncode == 0, res.stderr
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert rows["iso-good"]["status"] == "ok" and rows["iso-printer"]["status"] == "ok"
    assert rows["mb"]["status"] == "ok"
    assert rows["iso-int-params"]["status"] == "failed"
    assert rows["iso-int-params"]["error"] == (
        "planner 'iso-int-params' from fb-iso-malformed: 'fb_iso_malformed:IntParams' has params of type int, "
        "expected a tuple of followbench.params.ParamSpec"
    )
    assert "has params[0] of type str" in rows["iso-text-params"]["error"]
    assert "is a int, not a class or factory" in rows["iso-not-callable"]["error"]
    assert rows["iso-exits-on-load"]["error"].endswith("(SystemExit: the plugin called sys.exit(9))")


def test_running_a_malformed_planner_is_a_one_line_error(site: Path, tmp_path: Path) -> None:
    res = fb("run", "--planner", "iso-int-params", "--scenario", "mb-walk", "--out", str(tmp_path), paths=(site,))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines()[-1] == (
        "error: planner 'iso-int-params' from fb-iso-malformed: 'fb_iso_malformed:IntParams' has params of type "
        "int, expected a tuple of followbench.params.ParamSpec"
    )  # (the lines before it are what the printing plugin printed at import)

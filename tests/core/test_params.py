from __future__ import annotations

import pytest

from followbench.errors import ParamError
from followbench.params import ParamSpec, parse_assignments, resolve_params

SPECS = (
    ParamSpec(name="humans", type="int", default=20, low=5, high=30),
    ParamSpec(name="width", type="float", default=5.6, low=5.0, high=6.8),
    ParamSpec(name="crowd", type="str", default="orca", choices=("orca", "sfm", "cv")),
    ParamSpec(name="loop", type="bool", default=False),
)


def test_defaults_and_coercion() -> None:
    out = resolve_params(SPECS, {"humans": "10", "width": "6", "loop": "yes"})
    assert out == {"humans": 10, "width": 6.0, "crowd": "orca", "loop": True}
    assert resolve_params(SPECS, {"humans": 12.0})["humans"] == 12


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"humans": "3"}, "corridor-v1: parameter 'humans' must be an integer in [5, 30], got '3'"),
        ({"humans": "ten"}, "corridor-v1: parameter 'humans' must be an integer in [5, 30], got 'ten'"),
        ({"humans": 7.5}, "corridor-v1: parameter 'humans' must be an integer in [5, 30], got 7.5"),
        ({"width": "nan"}, "corridor-v1: parameter 'width' must be a number in [5, 6.8], got 'nan'"),
        ({"crowd": "rvo"}, "corridor-v1: parameter 'crowd' must be one of orca, sfm, cv, got 'rvo'"),
        ({"loop": "maybe"}, "corridor-v1: parameter 'loop' must be true or false, got 'maybe'"),
        (
            {"humas": 3},
            "corridor-v1: unknown parameter 'humas'; did you mean 'humans'? (known: crowd, humans, loop, width)",
        ),
    ],
)
def test_errors_name_the_parameter(values: dict, message: str) -> None:
    with pytest.raises(ParamError) as err:
        resolve_params(SPECS, values, owner="corridor-v1")
    assert str(err.value) == message


def test_parse_assignments() -> None:
    assert parse_assignments(["a=1", "b = x=y"]) == {"a": "1", "b": "x=y"}
    with pytest.raises(ParamError, match=r"^-p expects key=value, got 'oops'$"):
        parse_assignments(["oops"])
    with pytest.raises(ParamError, match=r"^parameter 'a' given twice$"):
        parse_assignments(["a=1", "a=2"])


def test_released_values_select_the_release_and_nothing_else() -> None:
    from followbench.params import COMPAT_MODES, NOT_RELEASED, compat_values

    specs = (
        ParamSpec(name="cost", type="str", default="arrival", choices=("arrival", "max"), released="max"),
        ParamSpec(name="gain", type="float", default=1.0, low=0.0, high=5.0),
        ParamSpec(name="fix", type="bool", default=True, released=False),
    )
    assert COMPAT_MODES == ("followbench", "released")
    assert compat_values(specs, "followbench") == {}
    assert compat_values(specs, "released") == {"cost": "max", "fix": False}
    assert specs[1].released is NOT_RELEASED and not specs[1].has_released
    assert specs[0].to_dict()["released"] == "max" and specs[1].to_dict()["released"] is None
    with pytest.raises(ParamError, match="compat must be one of followbench, released"):
        compat_values(specs, "paper")


def test_a_released_value_outside_the_allowed_values_fails_where_it_is_declared() -> None:
    with pytest.raises(ParamError, match="released value of 'cost'"):
        ParamSpec(name="cost", type="str", default="a", choices=("a", "b"), released="c")
    with pytest.raises(ParamError, match="released value of 'gain'"):
        ParamSpec(name="gain", type="float", default=1.0, low=0.0, high=5.0, released=9.0)

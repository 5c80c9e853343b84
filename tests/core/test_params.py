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

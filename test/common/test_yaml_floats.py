"""The bounded YAML loader reads numbers as YAML 1.2 (and rcl's params parser) do."""

import math

import pytest
import yaml

from wmr_controller.common.yaml_io import safe_load, safe_load_bounded


@pytest.mark.parametrize(
    "text, value",
    [("1e308", 1e308), ("1.0e3", 1000.0), ("-2E-5", -2e-05), ("+1e3", 1000.0), (".5", 0.5),
     ("1e12", 1e12), ("-0.0", -0.0), ("3.", 3.0)],
)  # fmt: skip
def test_exponent_floats_without_dot_or_sign_are_numbers(text, value):
    for load in (safe_load, safe_load_bounded):
        got = load(f"v: {text}")["v"]
        assert (
            isinstance(got, float)
            and got == value
            and math.copysign(1, got) == math.copysign(1, value)
        )
        assert got == float(text)  # what Python (and rcl's strtod) make of the same text


def test_pyyaml_alone_makes_them_strings():  # why the loader needs its own resolver
    assert yaml.safe_load("v: 1e308")["v"] == "1e308"


@pytest.mark.parametrize(
    "text, value",
    [("12", 12), ("0x10", 16), ("1_000", 1000), (".inf", math.inf), ("1.2.3", "1.2.3"),
     ("e5", "e5"), ("1e", "1e"), ("true", True), ("'1e3'", "1e3"), ("abc", "abc")],
)  # fmt: skip
def test_other_scalars_are_as_before(text, value):
    assert safe_load_bounded(f"v: {text}")["v"] == value
    assert type(safe_load_bounded(f"v: {text}")["v"]) is type(value)

"""The one number checker and the declarative parameter specs."""

import math

import numpy as np
import pytest
import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.numbers import integer, number, per_axis, positive, vector
from wmr_controller.common.params import NodeSpec, ParamSpec, choice, double, integer_param


@pytest.mark.parametrize(
    "value,message",
    [
        ("abc", "kv: expected a number or 3 numbers (x, y, theta), got 'abc'"),
        ("fast", "kv: expected a number or 3 numbers (x, y, theta), got 'fast'"),
        (True, "kv: expected a number or 3 numbers (x, y, theta), got True"),
        (None, "kv: expected a number or 3 numbers (x, y, theta), got None"),
        ([1.0, 2.0], "kv: expected 3 values (x, y, theta), got 2"),
        ([1.0, "a", 2.0], "kv.y: expected a number, got 'a'"),
        ([1.0, math.nan, 2.0], "kv.y: must be finite, got nan"),
        (-1.0, "kv.x: must be >= 0, got -1.0"),
        ({"x": 1}, "kv: expected a number or 3 numbers (x, y, theta), got {'x': 1}"),
    ],
)
def test_per_axis_never_iterates_a_string_and_names_the_axis(value, message):
    with pytest.raises(ConfigError) as info:
        per_axis(value, "kv")
    assert str(info.value) == message


def test_per_axis_broadcasts_and_takes_ints_and_numpy():
    assert per_axis(2, "kp") == (2.0, 2.0, 2.0)
    assert per_axis(np.array([1, 2, 3]), "kp") == (1.0, 2.0, 3.0)
    assert per_axis(np.float64(0.5), "kp") == (0.5, 0.5, 0.5)
    assert all(isinstance(v, float) for v in per_axis(1, "kp"))


def test_number_ranges_and_types():
    assert number(3, "n") == 3.0 and isinstance(number(3, "n"), float)
    assert positive(1e-300, "p") == 1e-300
    for bad, why in ((0.0, "must be > 0"), (math.inf, "must be finite"), ("1", "expected")):
        with pytest.raises(ConfigError, match=why):
            positive(bad, "p")
    with pytest.raises(ConfigError, match=r"n: must be <= 10, got 11.0"):
        number(11, "n", maximum=10)
    with pytest.raises(ConfigError, match="expected an integer"):
        integer(2.0, "i")
    with pytest.raises(ConfigError, match="expected an integer"):
        integer(True, "i")
    with pytest.raises(ConfigError, match=r"v\[1\]: must be finite"):
        vector([0.0, math.nan], "v", 2)
    with pytest.raises(ConfigError, match="expected 2 numbers"):
        vector("ab", "v", 2)


def test_a_double_takes_an_int_but_never_a_bool_or_a_string():
    p = double("rate", 1.0, "Rate", "Hz", 0.0, 100.0)
    assert p.check(5) == 5.0 and isinstance(p.check(5), float)
    for bad in (True, "5", None, [5.0], math.nan):
        with pytest.raises(ConfigError):
            p.check(bad)
    with pytest.raises(ConfigError, match=r"rate: must be <= 100, got 101.0"):
        p.check(101)


def test_a_spec_validates_defaults_rules_and_unknown_names():
    def rule(values):
        return "a: must be below b" if values["a"] >= values["b"] else None

    spec = NodeSpec(
        "n", "A node.", (double("a", 1.0, "A", "m"), integer_param("b", 2, "B")), (rule,)
    )
    assert spec.validate() == {"a": 1.0, "b": 2, "strict": False}  # every spec has strict
    with pytest.raises(ConfigError, match="a: must be below b"):
        spec.validate({"a": 3})
    with pytest.raises(ConfigError, match="c: unknown parameter of n"):
        spec.validate({"c": 1})
    with pytest.raises(ValueError, match="b: must be >= 3"):  # a default that fails its range
        NodeSpec("n", "", (integer_param("b", 2, "B", "", 3, 4),))


def test_the_generate_parameter_library_export_reads_back():
    spec = NodeSpec(
        "ct_controller",
        "x",
        (
            double("gains.x.p", 2.0, "Kp", "1/s^2", 0.0, 1e6),
            choice("controller_type", "pd_ct", ("pd_ct", "pid_ct"), "Law"),
            ParamSpec("topics", "string_array", [], "Topics", read_only=True),
            double("period", 0.02, "T", "s", gt=0.0),
        ),
    )
    tree = yaml.safe_load(spec.to_gpl_yaml())["ct_controller"]
    assert tree["gains"]["x"]["p"] == {
        "type": "double",
        "default_value": 2.0,
        "description": "Kp [1/s^2]",
        "validation": {"bounds<>": [0.0, 1e6]},
    }
    assert tree["controller_type"]["validation"] == {"one_of<>": [["pd_ct", "pid_ct"]]}
    assert tree["topics"]["read_only"] is True and tree["period"]["validation"] == {"gt<>": [0.0]}


def test_an_int_array_takes_integers_each_in_its_range_and_names_the_bad_one():
    p = ParamSpec("cpu_affinity", "int_array", [], "CPUs", validation={"gt_eq<>": [0]})
    assert p.check([]) == [] and p.check((3, 0)) == [3, 0]
    for bad, why in (
        (1, r"cpu_affinity: expected a list of integers, got 1"),
        ([0, 1.0], r"cpu_affinity\[1\]: expected an integer, got 1.0"),
        ([True], r"cpu_affinity\[0\]: expected an integer, got True"),
        ([2, -1], r"cpu_affinity\[1\]: must be >= 0, got -1"),
    ):
        with pytest.raises(ConfigError, match=why):
            p.check(bad)

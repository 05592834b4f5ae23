"""The spec vocabulary for files: nested dotted keys, required and unset values, unknown names
named with the nearest valid one (a warning, or an error with strict), duplicate YAML keys."""

import pytest
import yaml

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import (
    NodeSpec,
    boolean,
    double,
    doubles,
    flatten,
    nearest_name,
    string,
    unflatten,
    unknown_text,
)
from wmr_controller.common.yaml_io import load_yaml, safe_load_bounded

SPEC = NodeSpec(
    "demo",
    "A demo.",
    (
        double("gains.x.p", 2.0, "Kp", "1/s^2", 0.0, 1e6),
        double("gains.x.d", 1.0, "Kv", "1/s", 0.0, 1e6),
        double("duration", None, "Run", "s", gt=0.0, required=True),
        double("error_bound", None, "Bound", "m", gt=0.0, default_text="automatic"),
        doubles("start", [0.0, 0.0], "Start", "m", 2),
        string("name", "x", "Name"),
        boolean("quiet", False, "Quiet"),
    ),
)


def test_flatten_and_unflatten_are_inverse_and_keep_lists():
    tree = {"gains": {"x": {"p": 1.0, "d": 2.0}}, "start": [1.0, 2.0], "name": "a"}
    flat = flatten(tree)
    assert flat == {"gains.x.p": 1.0, "gains.x.d": 2.0, "start": [1.0, 2.0], "name": "a"}
    assert unflatten(flat) == tree


@pytest.mark.parametrize(
    ("typo", "nearest"),
    [
        ("gains.x.kp", "gains.x.p"),  # the example: kp for p
        ("gains.x.pp", "gains.x.p"),
        ("duraton", "duration"),
        ("eror_bound", "error_bound"),
        ("colour", None),  # nothing close
    ],
)
def test_the_nearest_valid_name_of_a_typo(typo, nearest):
    assert nearest_name(typo, SPEC.by_name) == nearest


def test_one_line_names_each_unknown_with_its_nearest():
    text = unknown_text(["gains.x.kp", "colour"], SPEC.by_name, "key")
    assert text == "colour: unknown key; gains.x.kp: unknown key (nearest valid name: gains.x.p)"
    assert "\n" not in text


def test_unknown_names_warn_once_and_are_ignored_or_are_an_error_with_strict():
    warnings = []
    values = SPEC.validate({"duration": 1.0, "gains.x.kp": 50.0, "duratio": 2.0}, warnings.append)
    assert len(warnings) == 1 and "gains.x.kp" in warnings[0] and "duratio" in warnings[0]
    assert "nearest valid name: gains.x.p" in warnings[0] and "strict" in warnings[0]
    assert values["gains.x.p"] == 2.0 and values["duration"] == 1.0  # the typo changed nothing
    with pytest.raises(ConfigError, match=r"^gains\.x\.kp: unknown parameter of demo"):
        SPEC.validate({"duration": 1.0, "gains.x.kp": 50.0, "strict": True}, warnings.append)
    with pytest.raises(ConfigError, match=r"^gains\.x\.kp: unknown"):
        SPEC.validate({"duration": 1.0, "gains.x.kp": 50.0})  # no warn callback: refused
    assert len(warnings) == 1


def test_required_unset_and_a_value_for_a_mapping():
    with pytest.raises(ConfigError, match=r"^duration: missing$"):
        SPEC.validate({})
    values = SPEC.validate({"duration": 3})
    assert values["error_bound"] is None and values["duration"] == 3.0
    with pytest.raises(ConfigError, match=r"^gains: expected a mapping of x\.d, x\.p"):
        SPEC.validate({"duration": 1.0, "gains": 5.0}, lambda text: None)
    assert SPEC["error_bound"].default_repr() == "automatic"
    assert SPEC["duration"].default_repr() == "required"
    assert "default_value" not in SPEC["duration"].to_gpl()  # GPL: no default, required


def test_a_prefixed_spec_checks_the_keys_under_its_prefix():
    inner = SPEC.prefixed("controller")
    assert "controller.gains.x.p" in inner.by_name and "strict" in inner.by_name
    with pytest.raises(ConfigError, match=r"^controller\.gains\.x\.p: must be >= 0, got -1\.0"):
        inner.validate({"controller.duration": 1.0, "controller.gains.x.p": -1.0})


def test_a_duplicate_yaml_key_is_an_error_naming_it_and_its_line(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("duration: 10.0\ncontroller:\n  type: pd_ct\nduration: 5.0\n")
    with pytest.raises(ConfigError) as info:
        load_yaml(path, "scenario")
    assert str(info.value) == f"scenario: {path}: duplicate key 'duration' at line 4"
    nested = tmp_path / "nested.yaml"
    nested.write_text("gains:\n  x: {p: 1.0, p: 2.0}\n")
    with pytest.raises(ConfigError, match="duplicate key 'p' at line 2"):
        load_yaml(nested, "scenario")
    # a merge may still be overridden: that is YAML's meaning, not a duplicate
    merged = safe_load_bounded("base: &b {a: 1, b: 2}\nd: {<<: *b, a: 3}\n")
    assert merged["d"] == {"a": 3, "b": 2}
    assert yaml.safe_load("a: 1\na: 2\n") == {"a": 2}  # what PyYAML alone would have done

"""A scenario's keys are the nodes' ParamSpecs where they mean the same thing (declared once),
the gains are ros2_control's vocabulary, unknown keys are one warning, and the rules between
keys (sample grid, duration, metrics window) refuse what every entry point would refuse."""

import copy
import dataclasses
import math
import re

import pytest

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.params import flatten, unflatten
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.base import GAIN_TERMS
from wmr_controller.laws.parameters import axis_gains, law_of_section, section_of_law
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.sim.scenario import load_scenario, parse_scenario
from wmr_controller.sim.scenario_spec import law_rows
from wmr_sim.plant_params import plant_spec

GOOD = {
    "controller": {
        "type": "pd_digital",
        "gains": axis_gains(kp=2.0, kv=1.0),
        "sample_period": 0.02,
    },
    "trajectory": {"type": "sinusoid", "c": 0.01},
    "duration": 1.0,
}


def good(**changes):
    """GOOD with keys set (``controller__gains__x__kp`` is ``controller.gains.x.kp``)."""
    return unflatten({**flatten(GOOD), **{k.replace("__", "."): v for k, v in changes.items()}})


def test_the_keys_that_mean_a_node_parameter_are_that_parameter():
    """Declared once: the same default, range and type as ct_controller's and plant_sim's."""
    node = controller_spec().by_name
    for kind in LAW_TYPES:
        for row in law_rows(kind):
            name = row.name.removeprefix("controller.")
            if name in ("type", "sample_period"):
                continue
            if name in node:  # gains and integral_limit
                theirs = node[name]
                assert (row.type, row.default_value, row.limits()) == (
                    theirs.type,
                    theirs.default_value,
                    theirs.limits(),
                ), name
            else:  # a law setting: ct_controller's <law>.<key>
                theirs = node[f"{kind}.{name}"]
                assert (row.default_value, row.limits()) == (theirs.default_value, theirs.limits())
        period = {p.name: p for p in law_rows(kind)}["controller.sample_period"]
        assert period.limits() == node["sample_period"].limits()
    scenario_step = load_scenario(CONFIG_DIR / "paper" / "pd_digital_case1.yaml")
    plant = plant_spec()["integration_step"]
    assert plant.limits() == {"minimum": 1e-6, "maximum": 0.1} and plant.default_value == 0.001
    assert scenario_step.integration_step == plant.default_value


@pytest.mark.parametrize("kind", list(LAW_TYPES))
def test_a_section_and_its_law_mapping_are_the_same_law(kind):
    """The scenario's section (gains per axis) and make_law's mapping (kp/kv/ki) build the
    same law, both ways: the translation loses and invents nothing."""
    cls = LAW_TYPES[kind]
    mapping = {"type": kind, "sample_period": 0.05}
    values = iter([3.0, 0.5, 7.0, 1.5, 2.5, 4.0, 0.25, 0.75, 1.25])
    for term in cls.gain_terms:
        mapping[term] = [next(values) for _ in AXES]
    if cls.takes_integral_limit:
        mapping["integral_limit"] = 0.3
    section = section_of_law(mapping)
    for i, axis in enumerate(AXES):
        for term in cls.gain_terms:
            assert section["gains"][axis][GAIN_TERMS[term][0]] == mapping[term][i]
    back = law_of_section(section)
    model = DiffDriveModel(robot_from_parameter_file())
    a, b = make_law(mapping, model), make_law(back, model)
    assert vars(a).get("gains") == vars(b).get("gains")
    assert a.sample_period == b.sample_period == 0.05
    assert getattr(a, "integral_limit", None) == getattr(b, "integral_limit", None)


def test_unknown_keys_are_one_warning_naming_the_nearest_and_change_nothing():
    warnings = []
    data = good(controller__gains__x__kp=50.0, durration=3.0, speed=1.0)
    scenario = parse_scenario(data, CONFIG_DIR, warn=warnings.append)
    assert len(warnings) == 1, warnings
    text = warnings[0]
    assert (
        "controller.gains.x.kp: unknown scenario key (nearest valid name: controller.gains.x.p)"
        in text
    )
    assert "durration: unknown scenario key (nearest valid name: duration)" in text
    assert "speed: unknown scenario key" in text
    assert scenario.controller["kp"] == [2.0, 2.0, 2.0] and scenario.duration == 1.0
    with pytest.raises(ConfigError, match=r"^controller\.gains\.x\.kp: unknown scenario key"):
        parse_scenario({**data, "strict": True}, CONFIG_DIR, warn=warnings.append)
    with pytest.raises(ConfigError, match=r"controller\.gains\.x\.kp: unknown"):
        parse_scenario(data, CONFIG_DIR, warn=warnings.append, strict=True)
    assert len(warnings) == 1


def test_the_papers_symbols_are_refused_with_their_new_name():
    data = copy.deepcopy(GOOD)
    data["controller"] = {"type": "pd_digital", "kp": 2.0, "kv": 1.0}
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, CONFIG_DIR)
    assert str(info.value).startswith("controller.kp: renamed gains.<axis>.p")


def test_a_gain_left_out_takes_ct_controllers_default():
    data = copy.deepcopy(GOOD)
    data["controller"]["gains"] = {"y": {"p": 5.0}}
    scenario = parse_scenario(data, CONFIG_DIR)
    node = controller_spec().by_name
    assert scenario.controller["kp"] == [node["gains.x.p"].default_value, 5.0, 2.0]
    assert scenario.controller["kv"] == [node[f"gains.{a}.d"].default_value for a in AXES]


def test_integral_limit_zero_is_none_as_on_the_node():
    data = copy.deepcopy(GOOD)
    data["controller"] = {"type": "pid_ct", "gains": axis_gains(kp=1.0, kv=1.0, ki=1.0)}
    assert parse_scenario(data, CONFIG_DIR).law().integral_limit is None
    data["controller"]["integral_limit"] = 0.0
    assert parse_scenario(data, CONFIG_DIR).law().integral_limit is None
    data["controller"]["integral_limit"] = 0.2
    assert parse_scenario(data, CONFIG_DIR).law().integral_limit == 0.2
    data["controller"]["integral_limit"] = -1.0
    with pytest.raises(ConfigError, match=r"^controller\.integral_limit: must be >= 0"):
        parse_scenario(data, CONFIG_DIR)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"controller__sample_period": 0.0215},
            "integration_step: 0.001 must divide the sample period 0.0215 into whole steps",
        ),
        (
            {"duration": 0.001},
            "duration: 0.001 s is shorter than one sample period (0.02 s): a run needs at "
            "least 2 samples",
        ),
        ({"duration": 1.01}, "duration: 1.01 s is not a whole number of sample periods of 0.02 s"),
        (
            {"metrics_from": 1.0},
            "metrics_from: 1 s is not before the end of the run (duration 1 s): no sample would "
            "be measured",
        ),
        ({"integration_step": 0.2}, "integration_step: must be <= 0.1, got 0.2"),
    ],
)
def test_the_rules_between_keys(changes, message):
    with pytest.raises(ConfigError) as info:
        parse_scenario(good(**changes), CONFIG_DIR)
    assert str(info.value) == message


def test_a_continuous_law_is_checked_against_the_nodes_sample_period():
    """A pd_ct without sample_period runs continuously offline but at 0.02 s on the node, in
    tune and sweep: its integration step must divide that too."""
    data = copy.deepcopy(GOOD)
    data["controller"] = {"type": "pd_ct", "gains": axis_gains(kp=1.0, kv=1.0)}
    scenario = parse_scenario(data, CONFIG_DIR)
    assert scenario.law().sample_period is None and scenario.sample_period == 0.02
    with pytest.raises(ConfigError, match="0.003 must divide the sample period 0.02"):
        parse_scenario({**data, "integration_step": 0.003}, CONFIG_DIR)


def test_another_duration_is_checked_as_the_scenarios_own():
    scenario = parse_scenario(good(metrics_from=0.5), CONFIG_DIR)
    assert scenario.with_duration(2.0).duration == 2.0 and scenario.with_duration(None) is scenario
    for value, why in (
        (0.4, "metrics_from: 0.5 s is not before the end"),
        (0.03, "--duration: 0.03 s is not a whole number of sample periods"),
        (math.inf, "--duration: must be finite"),
        (2e7, "--duration: must be <= 1e+07"),
    ):
        with pytest.raises(ConfigError, match=re.escape(why)):
            scenario.with_duration(value)


def test_every_shipped_scenario_loads_strictly():
    """No shipped file holds a key the spec does not know (strict: no warning)."""
    for folder in ("paper", "controllers"):
        for path in sorted((CONFIG_DIR / folder).glob("*.yaml")):
            load_scenario(path, strict=True)


def test_a_worst_case_file_round_trips_through_the_vocabulary():
    """What sweep writes is a scenario in the same vocabulary: read strictly, it is the law
    it was written from."""
    scenario = load_scenario(CONFIG_DIR / "paper" / "pid_ct_case2_quadratic.yaml")
    section = section_of_law(dict(scenario.controller))
    data = dict(scenario.raw, controller=section)
    again = parse_scenario(data, CONFIG_DIR, strict=True)
    assert again.controller == {k: v for k, v in scenario.controller.items()}
    assert dataclasses.asdict(again.controller_robot) == dataclasses.asdict(scenario.plant)

"""``tune`` and ``sweep`` know backstepping_ct and adaptive_ct: the search space is a law's
tunable settings with the ranges of their own ParamSpecs, a candidate's cost is the scalar
loop's, the tuned file is the law ct_controller loads, and a sweep over plant variations
reports adaptive_ct beside the fixed laws, its worst cases reproduced by ``experiment``."""

import json

import numpy as np
import pytest
import yaml

from wmr_controller.common.params import flatten
from wmr_controller.laws.parameters import law_mapping
from wmr_controller.laws.registry import LAW_TYPES, make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.loop_effects import DelayedNoisyLaw
from wmr_controller.sim.metrics import tracking_metrics
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools import sweep, tune
from wmr_controller.tuning.cost import CostSpec
from wmr_controller.tuning.search_space import SearchSpace

FIGURE = """\
name: short_figure
robot: bearcat_iii.yaml
controller: {type: backstepping_ct, sample_period: 0.02}
trajectory: {type: figure_eight, size: 2.0, peak_speed: 0.5}
duration: 3.0
integration_step: 0.005
initial_state: {x: 0.07071068, y: 0.07071068, theta: 0.78539816, v: 0.0, omega: 0.0}
metrics_from: 1.0
"""
FAST = ["--candidates", "6", "--generations", "2", "--variations", "2", "--quiet", "--in-process"]
KINEMATIC = ("k_x", "k_y", "k_theta", "k_v", "k_omega")
ADAPTATION = ("gamma_reduced_mass", "gamma_mass_cg_offset", "gamma_wheel_viscous_friction",
              "gamma_reduced_inertia", "window", "covariance")  # fmt: skip


@pytest.fixture
def figure(tmp_path):
    path = tmp_path / "short_figure.yaml"
    path.write_text(FIGURE)
    return path


def test_the_search_space_is_the_gains_or_the_tunable_settings():
    assert SearchSpace.of("pd_digital").names == ("kp", "kv")
    assert SearchSpace.of("pid_ct").names == ("kp", "kv", "ki")
    assert SearchSpace.of("pd_digital").size == 6
    assert SearchSpace.of("backstepping_ct").names == KINEMATIC
    assert SearchSpace.of("adaptive_ct").names == (*KINEMATIC, *ADAPTATION)
    options = tune.options_spec()
    for name in (*KINEMATIC, *ADAPTATION):
        spec = next(s for s in LAW_TYPES["adaptive_ct"].settings if s.name == name)
        lo, hi = spec.search_range  # the one range, on the setting's own spec
        assert options[f"{name}_range"].default_value == [lo, hi]
        assert 0.0 < lo < hi and spec.check(lo) == lo and spec.check(hi) == hi
        assert options[f"{name}_range"].limits().get("maximum") == spec.limits()["maximum"]
    space = SearchSpace.of("adaptive_ct")
    row = np.arange(1.0, space.size + 1.0)
    assert np.array_equal(space.row(space.with_row({}, row)), row)
    columns = space.per_robot(row[None, :])
    assert [float(columns[n][0]) for n in space.names] == list(row)


def test_a_candidate_costs_what_the_scalar_loop_gives(figure):
    """tune's batched cost of one adaptive_ct candidate (every coordinate its own value) on two
    variations (the nominal plant; a varied one with noisy odometry and a disturbance) against
    the scalar simulate of make_law(problem.spec(row)) on each."""
    scenario = load_scenario(figure)
    problem = tune.Problem(
        scenario, "adaptive_ct", CostSpec(), tune.VariationSpec(count=2),
        np.random.default_rng(7),
    )  # fmt: skip
    row = np.array([3.0, 40.0, 11.0, 20.0, 12.0, 0.3, 0.2, 0.1, 0.4, 0.5, 50.0])
    _, terms = problem.evaluate(row[None, :])
    spec = problem.spec(row)
    assert spec["k_y"] == 40.0 and spec["window"] == 0.5 and spec["gamma_reduced_mass"] == 0.3
    ise, worst = [], []
    for j, plant in enumerate(problem.plants):
        law = DelayedNoisyLaw(make_law(spec, problem.controller), problem.integration_step,
                              problem.noise[:, j])  # fmt: skip
        res = simulate(
            DiffDriveModel(plant), law, problem.trajectory, scenario.duration,
            problem.integration_step, scenario.start_state(problem.trajectory),
            disturbance=problem.disturbance[j],
        )  # fmt: skip
        stride = round(problem.period / problem.integration_step)
        m = tracking_metrics(res.t[::stride], res.error[::stride], scenario.metrics_from)
        keep = res.t[::stride] >= scenario.metrics_from
        e = res.error[::stride][keep]
        ise.append((m["x"]["ise"] + m["y"]["ise"]) / (2.0 * 0.01**2))  # span 2 s, s_p 1 cm
        worst.append(np.hypot(e[:, 0], e[:, 1]).max() / 0.01 + np.abs(e[:, 2]).max() / 0.01)
    assert problem.noise[:, 1].any() and problem.disturbance[1].any()
    assert terms["ise_position"][0] == pytest.approx(np.mean(ise), rel=1e-9)
    assert terms["max_error"][0] == pytest.approx(np.mean(worst), rel=1e-9)


@pytest.mark.parametrize("kind", ["backstepping_ct", "adaptive_ct"])
def test_the_tuned_file_is_the_law_ct_controller_and_sweep_load(kind, figure, tmp_path):
    out = tmp_path / "tuned.yaml"
    assert tune.main([str(figure), "--output", str(out), "--law", kind, *FAST]) == 0
    params = yaml.safe_load(out.read_text())["ct_controller"]["ros__parameters"]
    assert params["controller_type"] == kind and "gains" not in params
    settings = params[kind]
    assert set(settings) == {s.name for s in LAW_TYPES[kind].settings}  # every one, explicit
    space = SearchSpace.of(kind)
    options = tune.options_spec()
    for name in space.names:  # within the search bounds, 4 significant digits
        lo, hi = options[f"{name}_range"].default_value
        assert lo <= settings[name] <= hi and float(f"{settings[name]:.4g}") == settings[name]
    values = controller_spec().validate(flatten(params))
    law = make_law(law_mapping(values), DiffDriveModel(load_scenario(figure).controller_robot))
    assert all(getattr(law, n) == v for n, v in settings.items())
    spec, _ = sweep.controller_from_params(out)
    assert spec["type"] == kind and all(spec[n] == v for n, v in settings.items())


def test_ct_controller_node_loads_a_tuned_adaptive_file(figure, tmp_path, ros_context):
    from wmr_controller.nodes.controller_node import ControllerNode

    out = tmp_path / "tuned.yaml"
    assert tune.main([str(figure), "--output", str(out), "--law", "adaptive_ct", *FAST]) == 0
    settings = yaml.safe_load(out.read_text())["ct_controller"]["ros__parameters"]["adaptive_ct"]
    node = ControllerNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(out)])
    try:
        assert node.get_parameter("controller_type").value == "adaptive_ct"
        assert node.get_parameter("adaptive_ct.window").value == settings["window"]
        assert node.core.law.k_y == settings["k_y"]
        assert node.core.law.gamma[3] == settings["gamma_reduced_inertia"]
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--law", "point_ct"], "tune: --law: 'point_ct' has no batch form"),
        (["--k-x-range", "5", "1"], "tune: --k-x-range: expected LO < HI"),
        (["--window-range", "0.01", "1"], "tune: --window-range[0]: must be >= 0.05"),
        (["--gamma-reduced-mass-range", "0", "1"], "tune: --gamma-reduced-mass-range[0]: must be"),
    ],
)
def test_bad_ranges_and_laws_are_one_line(argv, message, figure, tmp_path, capsys):
    out = tmp_path / "out.yaml"
    assert tune.main([str(figure), "--output", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
def test_sweep_reports_adaptive_ct_beside_the_fixed_laws(tmp_path):
    """The shipped distribution, three variations: one report with the three laws, every worst
    case rerun by experiment's loop giving the sweep's numbers."""
    out = tmp_path / "sweep"
    argv = ["--distribution", "sweeps/adaptive_vs_fixed.yaml", "--output", str(out), "--count",
            "3", "--worst-cases", "1", "--in-process", "--no-plots", "--quiet"]  # fmt: skip
    assert sweep.main(argv) == 0
    report = json.loads((out / "report.json").read_text())
    laws = [s["law"] for s in report["scenarios"]]
    assert laws == ["pd_digital", "backstepping_ct", "adaptive_ct"]
    for s in report["scenarios"]:
        assert s["failures"] == 0
        assert s["worst"][0]["experiment_check"]["max_rel_diff"] < 1e-9
    written = yaml.safe_load((out / report["scenarios"][2]["worst"][0]["file"]).read_text())
    assert written["controller"]["type"] == "adaptive_ct" and written["controller"]["k_y"] == 49.0

"""``tune``: the cost terms on hand-computable runs, the failure penalty, reproducibility, the
parameter file ct_controller loads, the search beating the paper's gains, and its errors."""

import math
import re

import numpy as np
import pytest
import yaml
from scipy.integrate import quad

from wmr_controller.common.constants import AXES
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.paper_batch import make_batch_law
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Hold
from wmr_controller.runtime.controller_params import controller_spec
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.tools import tune
from wmr_controller.tuning.cost import CostSpec, cost_terms, total_cost

BEARCAT = robot_from_parameter_file()
PAPER_CASE = CONFIG_DIR / "paper" / "pd_digital_case1.yaml"
SHORT = """\
name: short_case
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  sample_period: 0.02
  gains: {x: {p: 2.0, d: 1.0}, y: {p: 2.0, d: 1.0}, theta: {p: 2.0, d: 1.0}}
trajectory: {type: sinusoid, c: 0.01}
duration: 2.0
initial_state: {x: 0.0, y: 0.01, theta: 0.0, v: 0.0, omega: 0.0}
"""
FAST = ["--candidates", "12", "--generations", "2", "--variations", "2", "--quiet", "--in-process"]


@pytest.fixture
def short_scenario(tmp_path):
    path = tmp_path / "short_case.yaml"
    path.write_text(SHORT)
    return path


def run_hold(pose, kp, duration=2.0, metrics_from=0.0):
    """The robot at rest at the origin, the reference held at ``pose``, PD with kv = 0."""
    law = make_batch_law("pd_digital", DiffDriveModel(BEARCAT), [kp], [[0.0] * 3])
    return simulate_batch(
        DiffDriveModel(BEARCAT), law, Hold(pose), duration, 0.01, np.zeros(5),
        metrics_from=metrics_from,
    )  # fmt: skip


def test_cost_terms_of_a_robot_that_does_not_move():
    """Zero gains at rest: tau3 = M 0 + N(q, 0) = 0, the error stays e0 = (0.2, -0.1, 0.05)."""
    run = run_hold([0.2, -0.1, 0.05], [0.0] * 3, duration=2.0, metrics_from=0.5)
    cost = CostSpec(position_scale=0.01, heading_scale=0.02)
    terms = cost_terms(run, cost, BEARCAT.max_wheel_torque)
    expected = {
        "ise_position": (0.2**2 + 0.1**2) / 0.01**2,  # (e_x^2 + e_y^2) span / (span s_p^2)
        "ise_heading": 0.05**2 / 0.02**2,
        "max_error": math.hypot(0.2, 0.1) / 0.01 + 0.05 / 0.02,
        "effort": 0.0,
        "saturation": 0.0,
        "failure": 0.0,
    }
    for k, v in expected.items():
        assert terms[k][0] == pytest.approx(v, rel=1e-12, abs=1e-15), k
    assert run.span == pytest.approx(1.5)
    weights = dict(cost.weights, ise_position=2.0, max_error=0.5)
    hand = 2.0 * 500.0 + 6.25 + 0.5 * (math.hypot(0.2, 0.1) / 0.01 + 2.5)
    assert total_cost(terms, weights)[0] == pytest.approx(hand, rel=1e-12)


def test_cost_terms_of_a_saturated_straight_pull():
    """Reference 100 m ahead, kp 50: both wheels at +max_wheel_torque throughout, so effort = 1
    and saturation = 1; the robot runs m_v dv/dt = 2 tau_max / r - f v (analytic)."""
    run = run_hold([100.0, 0.0, 0.0], [50.0, 0.0, 0.0], duration=2.0)
    terms = cost_terms(run, CostSpec(), BEARCAT.max_wheel_torque)
    assert terms["effort"][0] == pytest.approx(1.0, rel=1e-12)
    assert terms["saturation"][0] == 1.0
    model = DiffDriveModel(BEARCAT)
    force, f, m_v = (
        2 * BEARCAT.max_wheel_torque / BEARCAT.wheel_radius,
        model.f_wheel,
        model.reduced_mass,
    )

    def x(t):
        return force / f * (t - m_v / f * (1.0 - math.exp(-f * t / m_v)))

    ise_x = quad(lambda t: (100.0 - x(t)) ** 2, 0.0, 2.0)[0]
    assert terms["ise_position"][0] == pytest.approx(ise_x / (2.0 * 0.01**2), rel=1e-5)
    assert terms["max_error"][0] == pytest.approx(100.0 / 0.01)
    assert run.final_state[0, 0] == pytest.approx(x(2.0), rel=1e-9)


def make_problem(path, variations=2, seed=0, **cost):
    rng = np.random.default_rng(seed)
    scenario = load_scenario(path)
    spec = tune.VariationSpec(count=variations)
    return tune.Problem(scenario, "pd_digital", CostSpec(**cost), spec, rng)


def test_failure_penalty_fires_outside_the_sampled_pd_stability_region():
    """kp = 200, kv = 1 at T = 20 ms: kp T / 2 = 2 > kv, unstable (test_batch derives it)."""
    problem = make_problem(PAPER_CASE)
    gains = np.array([[200.0] * 3 + [1.0] * 3, [2.0] * 3 + [1.0] * 3])
    costs, terms = problem.evaluate(gains)
    assert costs[0] >= 1e6 and 1.0 <= terms["failure"][0] <= 2.0
    assert terms["failure"][1] == 0.0 and costs[1] < 100.0


def test_same_seed_same_file_other_seed_other_file(tmp_path, short_scenario):
    outputs = []
    for seed, name in ((0, "a"), (0, "b"), (1, "c")):
        out = tmp_path / f"{name}.yaml"
        assert (
            tune.main([str(short_scenario), "--output", str(out), "--seed", str(seed), *FAST]) == 0
        )
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1]
    assert outputs[0] != outputs[2]


def test_parameter_file_is_what_ct_controller_and_make_law_take(tmp_path, short_scenario):
    out = tmp_path / "tuned.yaml"
    assert tune.main([str(short_scenario), "--output", str(out), "--law", "pid_ct", *FAST]) == 0
    text = out.read_text()
    assert text.startswith("# ct_controller gains") and "short_case" in text and "seed 0" in text
    params = yaml.safe_load(text)["ct_controller"]["ros__parameters"]
    assert params["controller_type"] == "pid_ct"
    assert isinstance(params["sample_period"], float)
    for axis in AXES:
        assert set(params["gains"][axis]) == {"p", "d", "i"}
        assert all(isinstance(v, float) for v in params["gains"][axis].values())
    assert not re.search(r":\s*-?\d+\s*$", text, re.M)  # doubles written as 2.0, never 2
    spec = {
        "type": "pid_ct",
        "sample_period": params["sample_period"],
        **{
            k: [params["gains"][a][t] for a in AXES]
            for t, k in (("p", "kp"), ("d", "kv"), ("i", "ki"))
        },
    }
    law = make_law(spec, DiffDriveModel(BEARCAT))
    assert law.gains.kp == tuple(params["gains"][a]["p"] for a in AXES)
    declared = {p.name: p.default_value for p in controller_spec().params}
    flat = {f"gains.{a}.{t}": v for a in AXES for t, v in params["gains"][a].items()}
    flat.update(controller_type=params["controller_type"], sample_period=params["sample_period"])
    for name, value in flat.items():
        assert type(declared[name]) is type(value), name


def test_ct_controller_loads_the_file(tmp_path, short_scenario, ros_context):
    from wmr_controller.nodes.controller_node import ControllerNode

    out = tmp_path / "tuned.yaml"
    assert tune.main([str(short_scenario), "--output", str(out), *FAST]) == 0
    params = yaml.safe_load(out.read_text())["ct_controller"]["ros__parameters"]
    node = ControllerNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(out)])
    try:
        assert node.get_parameter("controller_type").value == "pd_digital"
        for axis in AXES:
            assert node.get_parameter(f"gains.{axis}.p").value == params["gains"][axis]["p"]
            assert node.get_parameter(f"gains.{axis}.d").value == params["gains"][axis]["d"]
        assert node.core.law.gains.kv == tuple(params["gains"][a]["d"] for a in AXES)
    finally:
        node.destroy_node()


def test_tuned_gains_beat_the_paper_gains_on_the_paper_case():
    problem = make_problem(PAPER_CASE, variations=3, seed=4)
    bounds = tune.GAIN_BOUNDS
    result = tune.cross_entropy_search(problem, bounds, 48, 3, np.random.default_rng(5))
    paper_cost = problem.evaluate(problem.scenario_gains()[None, :])[0][0]
    assert result.cost < 0.9 * paper_cost
    assert result.history == sorted(result.history, reverse=True)  # the best never gets worse


def test_report_splices_its_block_and_writes_tuned_files(tmp_path, monkeypatch):
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "short_case.yaml").write_text(SHORT)
    other_gains = SHORT.replace("short_case", "short_other").replace("p: 2.0,", "p: 7.0,")
    (tmp_path / "paper" / "short_other.yaml").write_text(other_gains)
    monkeypatch.setattr(tune, "CONFIG_DIR", tmp_path)
    doc = tmp_path / "tuning.md"
    doc.write_text(f"# Tuning\nbefore\n{tune.REPORT_BEGIN}\nold\n{tune.REPORT_END}\nafter\n")
    assert tune.main(["--report", "--output", str(doc), *FAST]) == 0
    text = doc.read_text()
    assert text.startswith("# Tuning\nbefore\n") and text.endswith("after\n") and "old" not in text
    tuned = [
        yaml.safe_load((tmp_path / "tuned" / f).read_text())
        for f in ("short_case.yaml", "short_other.yaml")
    ]
    assert tuned[0] == tuned[1]  # the search does not depend on the scenario's own gains
    assert "short_other" in (tmp_path / "tuned" / "short_other.yaml").read_text()
    rows = [r for r in text.splitlines() if r.startswith("| short_case | ")]
    axis_rows = [r.split("|")[2:-1] for r in rows if r.split("|")[2].strip() in AXES]
    assert [r[0].strip() for r in axis_rows] == list(AXES)
    for row in axis_rows:  # ratio = tuned / paper, for max and RMS
        a, b, ratio, c, d, ratio2 = (float(v) for v in row[1:])
        assert ratio == pytest.approx(b / a, rel=2e-3) and ratio2 == pytest.approx(d / c, rel=2e-3)


@pytest.mark.parametrize(
    "argv",
    [
        ["missing.yaml", "--output", "{out}"],
        ["{scenario}", "--output", "{out}", "--candidates", "1"],
        ["{scenario}", "--output", "{out}", "--law", "nope"],
        ["{scenario}", "--output", "{out}", "--seed", "abc"],
        ["{scenario}", "--output", "{out}", "--kp-range", "5", "1"],
        ["{scenario}", "--output", "{out}", "--integration-step", "0.007"],
        ["{scenario}", "--output", "{out}", "--unknown"],
        ["{scenario}"],
        ["{bad}", "--output", "{out}"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, tmp_path, short_scenario, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SHORT.replace("x: {p: 2.0,", "x: {p: -2.0,"))
    out = tmp_path / "out.yaml"
    argv = [a.format(scenario=short_scenario, out=out, bad=bad) for a in argv]
    assert tune.main(argv + ["--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tune: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()

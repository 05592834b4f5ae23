"""docs/reproduction.md is what the code makes; the paper scenarios run; the lateral-error model.

The document is regenerated in memory (figures skipped: their links are the same) and must
match the committed file exactly: rerun ``python -m wmr_controller.study.reproduction`` after
changing the code, the scenarios or the robot. The lateral-error tests check the explanation's model
against analytic expectations, independently of the document.
"""

import dataclasses
import difflib
import math
import re

import numpy as np
import pytest

from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PdDigitalComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.paper import Quadratic, Sinusoid
from wmr_controller.sim.closed_loop import run_scenario, simulate
from wmr_controller.sim.scenario import load_scenario
from wmr_controller.study.lateral_error import (
    FeasibleSinusoid,
    demanded_drift,
    holonomic_error,
    lateral_gain,
    predicted_lateral_error,
)
from wmr_controller.study.reproduction import DOC, FIGURES, build_document
from wmr_controller.study.reproduction_format import g3
from wmr_controller.study.reproduction_runs import GROUPS, PAPER_DIR

BEARCAT = robot_from_parameter_file()
STEMS = [stem for _, stems in GROUPS for stem in stems]


@pytest.fixture(scope="module")
def document():
    text, written = build_document(figures_dir=None)
    assert written == []
    return text


@pytest.mark.slow("runs every experiment of the paper to regenerate docs/reproduction.md")
def test_committed_document_is_up_to_date(document):
    committed = DOC.read_text()
    if committed != document:
        diff = "".join(
            list(
                difflib.unified_diff(
                    committed.splitlines(True), document.splitlines(True), "committed", "code"
                )
            )[:40]
        )
        pytest.fail(f"{DOC} is stale; run python -m wmr_controller.study.reproduction\n{diff}")


@pytest.mark.slow("runs every experiment of the paper to regenerate docs/reproduction.md")
def test_every_figure_link_exists_and_none_is_orphaned(document):
    links = set(re.findall(r"\]\(figures/reproduction/([\w.]+\.png)\)", document))
    assert {f"{stem}.png" for stem in STEMS} <= links
    on_disk = {p.name for p in FIGURES.glob("*.png")}
    assert links == on_disk
    assert sum(p.stat().st_size for p in FIGURES.glob("*.png")) < 5e6


def test_every_paper_scenario_is_in_the_document():
    assert sorted(p.stem for p in PAPER_DIR.glob("*.yaml")) == sorted(STEMS)


@pytest.mark.parametrize("stem", STEMS)
def test_paper_scenario_loads_runs_and_states_its_choices(stem):
    scenario = load_scenario(PAPER_DIR / f"{stem}.yaml")
    assert scenario.name == stem
    assert scenario.raw.get("notes")  # what the paper reports
    assert f"{g3(scenario.duration)} s" in scenario.description
    assert "start at rest" in scenario.description
    assert scenario.initial_state is not None and scenario.initial_state.v == 0.0
    result = run_scenario(scenario, duration=1.0)
    assert result.t[-1] == pytest.approx(1.0)
    assert np.all(np.isfinite(result.error))


def test_g3_text_is_stable():
    assert [g3(v) for v in (0.0, -0.0, -1e-9, 0.000901, -0.0191, 1000.0, 15.66, 2.0)] == [
        "0", "0", "0", "0.000901", "-0.0191", "1000", "15.7", "2",
    ]  # fmt: skip


# ---- the lateral-error model of the explanation --------------------------------------------
def _run_digital(robot, trajectory, kp=2.0, kv=1.0, duration=10.0):
    """The digital law (T = 20 ms; the paper's Case I gains by default) from rest on q_d(0)."""
    model = DiffDriveModel(robot)
    law = PdDigitalComputedTorque(model, Gains.create(kp=kp, kv=kv), 0.02)
    q, _, _ = trajectory.evaluate(0.0)
    start = RobotState(q[0], q[1], q[2])
    return model, simulate(model, law, trajectory, duration, 0.001, start)


def test_cg_on_axle_y_error_is_the_infeasible_lateral_motion():
    """d = 0, heading ~ c sin t: y moves only by v sin(th) ~ c^2 cos t sin t, so from y = c
    e_y = c cos t - c - c^2 sin^2 t / 2, up to the start's transient times v (O(c^2))."""
    c = 0.01
    model, result = _run_digital(dataclasses.replace(BEARCAT, cg_offset=0.0), Sinusoid(c))
    t = result.t
    expected = c * np.cos(t) - c - 0.5 * c**2 * np.sin(t) ** 2
    np.testing.assert_allclose(result.error[:, 1], expected, atol=0.5 * c**2)
    assert np.max(np.abs(result.error[:, 2])) < 0.5 * c  # the heading is free to follow


@pytest.mark.parametrize("d", [0.1, 0.3])
def test_cg_ahead_trades_heading_for_lateral_error(d):
    """d > 0, a loop fast against the 1 rad/s reference (kp = 25, kv = 10): the yaw row keeps
    E = m d e_y + I' e_th ~ 0, so e_th = -k e_y with k = m d / I', max |e_y| ~ 2c / (1 + d k),
    and e_y follows the first-order model (*)."""
    c = 0.01
    robot = dataclasses.replace(BEARCAT, cg_offset=d)
    model, result = _run_digital(robot, Sinusoid(c), kp=25.0, kv=10.0)
    b, r = 0.5 * robot.wheel_separation, robot.wheel_radius
    k = robot.mass * d / (robot.inertia_z + 2 * robot.wheel_inertia * b**2 / r**2)
    assert lateral_gain(model) == pytest.approx(k)
    late = result.t > 3.0  # after the x / heading transient of the start at rest
    e_y, e_th = result.error[late, 1], result.error[late, 2]
    np.testing.assert_allclose(e_th, -k * e_y, atol=0.005 * c)
    assert np.max(np.abs(e_y)) == pytest.approx(2 * c / (1 + d * k), rel=0.05)
    model_ey = predicted_lateral_error(Sinusoid(c), model, result.t)[late]
    np.testing.assert_allclose(e_y, model_ey, atol=0.005 * c)


def test_model_integrates_the_feasibility_residual():
    traj = Quadratic(0.005, 0.008, 0.001)
    t = np.linspace(0.0, 10.0, 2001)
    on_axle = DiffDriveModel(dataclasses.replace(BEARCAT, cg_offset=0.0))
    drift = demanded_drift(traj, 0.0, t)
    np.testing.assert_allclose(predicted_lateral_error(traj, on_axle, t), drift)
    q, _, _ = traj.evaluate(t)  # th_d ~ 0: the drift is y_d - y_d(0) to first order
    np.testing.assert_allclose(drift, q[:, 1] - q[0, 1], atol=2e-3 * np.max(np.abs(drift)))
    ahead = predicted_lateral_error(traj, DiffDriveModel(BEARCAT), t)
    assert 0.0 < ahead[-1] < drift[-1]  # the heading's trade and the forward motion reduce it


@pytest.mark.parametrize("d", [0.0, 0.3])
def test_feasible_sinusoid_is_feasible_and_consistent(d):
    traj = FeasibleSinusoid(0.05, d, 10.0)
    t = np.linspace(0.0, 10.0, 4001)
    assert np.max(np.abs(traj.feasibility_residual(t, d))) < 1e-12
    q, dq, d2q = traj.evaluate(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(q[:, 1], h)[2:-2], dq[2:-2, 1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(dq[:, 1], h)[2:-2], d2q[2:-2, 1], atol=1e-5)
    with pytest.raises(ValueError):
        traj.evaluate(10.5)


def test_holonomic_error_is_the_analytic_solution():
    t = np.linspace(0.0, 5.0, 501)
    e0, de0 = 0.2, -0.1  # critically damped, kp = 4, kv = 4: (e0 + (de0 + 2 e0) t) e^-2t
    expected = (e0 + (de0 + 2 * e0) * t) * np.exp(-2 * t)
    np.testing.assert_allclose(holonomic_error(4.0, 4.0, 0.0, e0, de0, t), expected, atol=1e-12)
    np.testing.assert_allclose(holonomic_error(0.0, 0.0, 0.0, e0, de0, t), e0 + de0 * t, atol=1e-12)
    sampled = holonomic_error(2.0, 1.0, 0.0, e0, de0, np.arange(0.0, 5.0, 0.02), period=0.02)
    smooth = holonomic_error(2.0, 1.0, 0.0, e0, de0, np.arange(0.0, 5.0, 0.02))
    assert np.max(np.abs(sampled - smooth)) < 0.02 * e0  # a 20 ms ZOH barely changes it
    assert math.isfinite(sampled[-1])

"""Identification of the reduced dynamics (model/identification.py) against the plant that made
the data: the offline loop integrates the true robot (RK4), the identification sees only its
sampled speeds and held torques, as plant_sim records them."""

from dataclasses import replace

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.model import identification as ident
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.sim.scenario import load_scenario

SCENARIO = "config/identification/excitation.yaml"
PERIOD_STEPS = 20  # 20 ms samples of the 1 ms integration


def recorded(result, steps=PERIOD_STEPS) -> ident.Samples:
    """What plant_sim publishes at each sample t_k: v, omega, and the effort it applied over
    [t_{k-1}, t_k) (zero at t_0)."""
    state = result.state[::steps]
    tau = result.tau_wheels[::steps]
    held = np.vstack([[0.0, 0.0], tau[:-1]])
    return ident.Samples(result.t[::steps], state[:, 3], state[:, 4], held[:, 0], held[:, 1])


@pytest.fixture(scope="module")
def excitation():
    scenario = load_scenario(SCENARIO)
    return scenario, recorded(run_scenario(scenario, 60.0))


def geometry(robot):
    return robot.wheel_radius, 0.5 * robot.wheel_separation


def test_the_altered_plant_is_what_the_issue_names():
    nominal = robot_from_parameter_file()
    plant = load_scenario(SCENARIO).plant
    assert plant.mass == pytest.approx(1.3 * nominal.mass)
    assert plant.inertia_z == pytest.approx(0.75 * nominal.inertia_z)
    assert plant.cg_offset == 0.15 and nominal.cg_offset == 0.10
    assert plant.wheel_viscous_friction == pytest.approx(2.0 * nominal.wheel_viscous_friction)


def test_noise_free_recording_gives_theta_within_half_a_percent(excitation):
    scenario, samples = excitation
    truth = ident.reduced_parameters(scenario.plant)
    result = ident.identify(samples, *geometry(scenario.plant))
    assert np.all(np.abs(result.theta / truth - 1.0) < 0.005), result.theta / truth - 1.0
    assert result.condition < 10.0  # the excitation reference sees every parameter


@pytest.mark.parametrize("seed", range(5))
def test_noisy_odometry_gives_theta_within_3_percent_and_covered(excitation, seed):
    """Gaussian noise of 1 % of the peak speed on v and of the peak yaw rate on omega."""
    scenario, samples = excitation
    truth = ident.reduced_parameters(scenario.plant)
    sigma_v = 0.01 * np.abs(samples.v).max()
    sigma_w = 0.01 * np.abs(samples.omega).max()
    noisy = samples.with_noise(sigma_v, sigma_w, seed)
    result = ident.identify(noisy, *geometry(scenario.plant))
    assert np.all(np.abs(result.theta / truth - 1.0) < 0.03), result.theta / truth - 1.0
    z = (result.theta - truth) / result.standard_error
    assert np.all(np.abs(z) < 3.0), z  # the standard errors cover the true values
    assert np.sqrt(result.omega_noise_variance) == pytest.approx(sigma_w, rel=0.2)


def test_sampled_efforts_use_the_trapezoid_and_held_the_interval(excitation):
    """The same data read with the wrong hold convention fit visibly worse (the convention
    matters, and the default is plant_sim's)."""
    scenario, samples = excitation
    right = ident.identify(samples, *geometry(scenario.plant), hold="held")
    wrong = ident.identify(samples, *geometry(scenario.plant), hold="sampled")
    assert right.residual_rms[0] < 0.5 * wrong.residual_rms[0]


def test_a_straight_line_does_not_excite_the_turning_parameters():
    scenario = load_scenario(SCENARIO)
    n = 600
    t = np.arange(n) * 0.02
    v = 0.3 + 0.1 * np.sin(t)
    zero = np.zeros(n)
    samples = ident.Samples(t, v, zero, 5.0 + zero, 5.0 + zero)
    with pytest.raises(ConfigError, match="does not excite"):
        ident.identify(samples, *geometry(scenario.plant))


def test_physical_parameters_invert_reduced_parameters():
    """theta of a robot, then back with its own wheel inertia (or mass) fixed: the robot."""
    robot = load_scenario(SCENARIO).plant
    theta = ident.reduced_parameters(robot)
    nominal = robot_from_parameter_file()
    for fixed, value in (("wheel_inertia", robot.wheel_inertia), ("mass", robot.mass)):
        back = ident.physical_parameters(theta, nominal, fixed, value)
        for name in ("mass", "inertia_z", "cg_offset", "wheel_inertia", "wheel_viscous_friction"):
            assert getattr(back, name) == pytest.approx(getattr(robot, name), rel=1e-12)
    with pytest.raises(ConfigError, match="fix.mass"):
        ident.physical_parameters(theta, nominal, "mass", 1e4)  # leaves a negative J


def test_the_identified_model_predicts_what_the_nominal_cannot(excitation):
    scenario, samples = excitation
    fit, check = samples.part(0, 2100), samples.part(2100, len(samples))
    result = ident.identify(fit, *geometry(scenario.plant))
    nominal = robot_from_parameter_file()
    robot = ident.physical_parameters(result.theta, nominal, "wheel_inertia", 0.18)

    mine = ident.prediction_errors(DiffDriveModel(robot), check)
    theirs = ident.prediction_errors(DiffDriveModel(nominal), check)
    true = ident.prediction_errors(DiffDriveModel(scenario.plant), check)
    for kind in ("one_step", "free_run"):
        for axis in ("v", "omega"):
            assert true[kind][axis] < 1e-9  # the validation integrates as the plant does
            assert mine[kind][axis] < 0.01 * theirs[kind][axis], (kind, axis, mine, theirs)


def test_identified_file_tracks_the_figure_eight_as_the_true_file_does(excitation, tmp_path):
    """backstepping_ct on the figure-eight, plant = the altered robot, controller model = the
    identified file vs the plant's own file: max position error within 10 %."""
    scenario, samples = excitation
    result = ident.identify(samples, *geometry(scenario.plant))
    robot = ident.physical_parameters(result.theta, robot_from_parameter_file(), "mass", 195.0)
    figure = load_scenario("figure_eight_backstepping_ct")
    errors = {}
    for name, model in (("true", scenario.plant), ("identified", robot)):
        run = run_scenario(replace(figure, plant=scenario.plant, controller_robot=model), 20.0)
        keep = run.t >= figure.metrics_from
        errors[name] = float(np.hypot(*run.error[keep, :2].T).max())
    assert errors["identified"] <= 1.1 * errors["true"] + 1e-6, errors

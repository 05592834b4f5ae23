"""adaptive_ct (laws/adaptive.py) on the altered Bearcat III of issue 34, starting from the
nominal model: against backstepping_ct given the nominal and the plant's own file."""

from dataclasses import replace

import numpy as np
import pytest

from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.identification import THETA_NAMES, reduced_parameters
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.loop_effects import wrap_law
from wmr_controller.sim.scenario import load_scenario

FIGURE = load_scenario("figure_eight_backstepping_ct")
PLANT = load_scenario("config/identification/excitation.yaml").plant  # the altered robot
NOMINAL = FIGURE.plant


def run(kind, model, duration, scenario=FIGURE, record=None, **settings):
    """The scenario's loop on the altered plant; ``record``: {t: theta_hat} at whole 100 s,
    and under "outside" the samples whose theta_hat left the projection box."""
    controller = dict(scenario.controller, type=kind, **settings)
    sc = replace(scenario, plant=PLANT, controller_robot=model, controller=controller)
    law, trajectory = sc.law(), sc.trajectory()
    if record is not None:
        inner, step = law.law if hasattr(law, "law") else law, [0]
        record["outside"] = 0

        def after_output(saturated, original=inner.after_output):
            original(saturated)
            step[0] += 1
            inside = np.all(inner.theta >= inner.lower) and np.all(inner.theta <= inner.upper)
            record["outside"] += int(not inside)
            if step[0] % 5000 == 0:  # every 100 s of 20 ms samples
                record[step[0] * 0.02] = inner.theta.copy()

        inner.after_output = after_output
    result = simulate(
        DiffDriveModel(PLANT), law, trajectory, duration, sc.integration_step,
        sc.start_state(trajectory), disturbance=sc.disturbance,
    )  # fmt: skip
    return law, result


def rms_from(result, start):
    samples = result.error[::20][result.t[::20] >= start]
    return float(np.sqrt(np.mean(samples[:, 0] ** 2 + samples[:, 1] ** 2)))


@pytest.fixture(scope="module")
def runs():
    return {
        "nominal": run("backstepping_ct", NOMINAL, 90.0)[1],
        "true": run("backstepping_ct", PLANT, 90.0)[1],
        "adaptive": run("adaptive_ct", NOMINAL, 90.0),
    }


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
def test_adaptive_beats_the_nominal_model_50_times_from_20_s(runs):
    assert rms_from(runs["adaptive"][1], 20.0) * 50.0 <= rms_from(runs["nominal"], 20.0)


def test_adaptive_within_3_times_the_true_model_from_60_s(runs):
    assert rms_from(runs["adaptive"][1], 60.0) <= 3.0 * rms_from(runs["true"], 60.0)


def test_the_estimate_converges_to_the_plant(runs):
    law, _ = runs["adaptive"]
    truth = reduced_parameters(PLANT)
    assert np.all(np.abs(law.theta / truth - 1.0) < 0.01), law.theta / truth
    assert law.axle_offset() == pytest.approx(PLANT.cg_offset, abs=1e-3)


def test_frozen_it_is_backstepping_ct():
    """freeze: theta stays the model's; the torques are backstepping_ct's (AD1 is ID1-ID2)."""
    frozen, a = run("adaptive_ct", NOMINAL, 5.0, freeze=True)
    _, b = run("backstepping_ct", NOMINAL, 5.0)
    assert np.array_equal(frozen.theta, frozen.theta_0)
    assert np.allclose(a.tau_wheels, b.tau_wheels, rtol=0, atol=1e-9)


@pytest.mark.slow("several seconds in-process: the full suite runs it, the fast tier does not")
def test_the_projection_keeps_absurd_data_in_the_physical_box():
    law = make_law({"type": "adaptive_ct", "sample_period": 0.02}, DiffDriveModel(NOMINAL))
    rng = np.random.default_rng(3)
    for _ in range(2000):
        q, dq = rng.normal(0, 5, 3), rng.normal(0, 50, 3)
        law.compute(q, dq, rng.normal(0, 5, 3), rng.normal(0, 50, 3), rng.normal(0, 500, 3), 0.02)
        assert np.all(law.theta >= law.lower) and np.all(law.theta <= law.upper)
    assert law.theta[0] > 0 and law.theta[3] > 0 and law.theta[2] >= 0


def noisy_disturbed():
    """Noisy odometry (1 mm, 1 mrad, 1 cm/s, 1 % of the peak speed) and a constant
    disturbance the model lacks: 5 N along x and a yaw torque of 2 N m."""
    return replace(
        FIGURE,
        measurement_noise={"std": [1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2], "seed": 7},
        disturbance=(5.0, 0.0, 2.0),
    )


@pytest.mark.slow("ten minutes of noisy, disturbed driving")
def test_no_drift_over_ten_minutes_with_noise_and_a_disturbance():
    """The default (prediction-error adaptation, AD4), 600 s. The bounds, and why:

    * every sample's theta_hat inside the projection box (what the projection guarantees);
    * from 100 s on, each parameter within 10 % of the plant's. The noise alone leaves 2 %
      after a minute (bench/results_identification.json); the disturbance, which no column
      of the regression holds, biases the fit while its laps are incomplete: 2 N m over a
      window against m d's term of about 7 N m s, cancelling over the figure-eight's two
      turning senses (measured: at most 5.4 %, on m d, at 200 s);
    * no drift: over the last 5 minutes no parameter gets further from the plant's than it
      was at 5 minutes by more than 1 %. Without forgetting, AD4 is the least-squares fit
      of all windows so far: a stationary estimate only fluctuates, by about its standard
      error at 5 minutes (0.5 %: 1 % at 60 s over sqrt(5)), so 1 % is two of them, while a
      drifting one (the plain gradient on biased data) moves steadily;
    * the tracking error does not grow, and stays within 2 cm."""
    estimates = {}
    law, result = run("adaptive_ct", NOMINAL, 600.0, noisy_disturbed(), record=estimates)
    assert estimates.pop("outside") == 0
    truth = reduced_parameters(PLANT)
    error = {t: np.abs(theta / truth - 1.0) for t, theta in estimates.items()}
    assert all(np.all(error[t] <= 0.10) for t in error if t >= 100.0), error
    later = np.max([error[t] for t in error if t > 300.0], axis=0)
    assert np.all(later <= error[300.0] + 0.01), (error[300.0], later)
    late, later = rms_between(result, 300, 450), rms_between(result, 450, 600)
    assert later < 1.5 * late + 1e-4  # no growth
    assert rms_from(result, 60.0) < 0.02  # within 2 cm of the reference


@pytest.mark.slow("long noisy runs of each robust modification")
@pytest.mark.parametrize("robust", ["sigma", "dead_zone"])
def test_the_gradient_term_stays_bounded_with_noise(robust):
    """With the tracking-error gradient (AD3) on, noise and the disturbance bias it; the
    projection keeps the estimate in its physical box and the tracking error bounded."""
    gains = {f"gamma_{n}": 0.1 for n in THETA_NAMES}
    law, result = run("adaptive_ct", NOMINAL, 300.0, noisy_disturbed(), robust=robust, **gains)
    assert np.all(law.theta >= law.lower) and np.all(law.theta <= law.upper)
    assert rms_from(result, 60.0) < 0.05


def rms_between(result, start, end):
    t = result.t[::20]
    samples = result.error[::20][(t >= start) & (t < end)]
    return float(np.sqrt(np.mean(samples[:, 0] ** 2 + samples[:, 1] ** 2)))


EXCITATION = load_scenario("config/identification/excitation.yaml")


def estimate_errors(noise_seed=None, duration=60.0):
    """adaptive_ct from the nominal model under the excitation reference, on the altered
    plant: {t: |theta_hat / theta - 1| per parameter} at t = 0 and every 10 s."""
    scenario = replace(EXCITATION, controller=dict(EXCITATION.controller, type="adaptive_ct"))
    if noise_seed is not None:  # 6 mm/s on every velocity: 1 % of the reference's peak_speed
        std = [1e-3, 1e-3, 1e-3, 6e-3, 6e-3, 6e-3]
        scenario = replace(scenario, measurement_noise={"std": std, "seed": noise_seed})
    law, truth, step = scenario.law(), reduced_parameters(scenario.plant), [0]
    errors = {0.0: np.abs(law.theta / truth - 1.0)}

    def after_output(saturated, original=law.after_output):
        original(saturated)
        step[0] += 1
        if step[0] % 500 == 0:
            errors[step[0] * 0.02] = np.abs(law.theta / truth - 1.0)

    law.after_output = after_output
    trajectory = scenario.trajectory()
    simulate(
        DiffDriveModel(scenario.plant), wrap_law(law, scenario, duration), trajectory, duration,
        scenario.integration_step, scenario.start_state(trajectory),
    )  # fmt: skip
    return errors


def test_the_estimate_converges_under_the_excitation_reference():
    """Noise-free, the largest relative error (50 %: c, nominal against the plant's) shrinks
    1000 times within 10 s, to the floor of the windows' trapezoid integrals (identify's
    noise-free error, 0.03 %), and stays there."""
    errors = estimate_errors()
    start = errors[0.0].max()
    assert start == pytest.approx(0.5, abs=1e-9)  # friction x2: the worst of the four
    assert all(errors[t].max() <= 1e-3 * start for t in errors if t >= 10.0), errors
    assert errors[60.0].max() <= errors[10.0].max()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_with_noisy_odometry_the_estimate_converges_within_the_noise(seed):
    """6 mm/s of noise on the odometry's velocities (1 % of the reference's peak_speed, 0.6 m/s):
    within 60 s the largest relative error shrinks 25 times (to 2 %, about what `identify`
    reaches with such noise in a minute)."""
    errors = estimate_errors(seed)
    assert errors[60.0].max() <= errors[0.0].max() / 25.0, errors[60.0]

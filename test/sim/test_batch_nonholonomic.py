"""The batched backstepping_ct and adaptive_ct (laws/nonholonomic_batch.py), a second formulation
of laws/nonholonomic.py and laws/adaptive.py: in closed loop, each batch robot reproduces the
scalar ``simulate`` with the scalar law (same plant, disturbance, noisy odometry), to 1e-9 m,
through the reference projection, the saturation, adaptive_ct's RLS windows and its gradient
with each robustness mode; the state each robot ends with is the scalar law's.
"""

import dataclasses

import numpy as np
import pytest

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.batch_forms import batch_form, batch_law
from wmr_controller.laws.registry import make_law
from wmr_controller.model.dynamics import DiffDriveModel, batch_model
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import FigureEight
from wmr_controller.reference.paper import Sinusoid
from wmr_controller.sim import batch_kernel
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.closed_loop import simulate
from wmr_controller.sim.loop_effects import DelayedNoisyLaw
from wmr_controller.sim.metrics import tracking_metrics

BEARCAT = robot_from_parameter_file()
PERIOD, STEP, RATIO = 0.02, 0.005, 4
PLANTS = [  # the kind of variations tune and sweep draw: the CG offset moves adaptive_ct's d_hat
    BEARCAT,
    dataclasses.replace(BEARCAT, mass=170.0, cg_offset=0.13),
    dataclasses.replace(BEARCAT, inertia_z=19.0, wheel_viscous_friction=0.8),
    dataclasses.replace(BEARCAT, mass=120.0, cg_offset=0.07, wheel_viscous_friction=1.2),
]
DISTURBANCES = [(0.0, 0.0, 0.0), (1.5, -2.0, 0.3), (-1.0, 0.5, -0.4), (0.5, 0.5, 0.1)]
SETTINGS = [  # default, slower, brisk and saturating, one that differs in every setting
    {},
    {"k_x": 2.0, "k_y": 30.0, "k_theta": 8.0, "k_v": 25.0, "k_omega": 10.0},
    {"k_x": 8.0, "k_y": 100.0, "k_theta": 20.0, "k_v": 40.0, "k_omega": 40.0},
    {"k_x": 3.0, "k_y": 60.0, "k_theta": 12.0, "k_v": 12.0, "k_omega": 20.0,
     "feasibility_tol": 5e-3, "hold_speed": 2e-3},
]  # fmt: skip
ADAPTATION = [  # adaptive_ct's own settings per robot: windows, covariances, forgetting, gains
    {},
    {"window": 0.5, "covariance": 30.0, "gamma_reduced_mass": 0.5, "gamma_mass_cg_offset": 0.2,
     "gamma_wheel_viscous_friction": 0.3, "gamma_reduced_inertia": 0.4},
    {"window": 1.3, "forgetting": 0.98, "covariance": 1000.0, "gamma_reduced_inertia": 1.0},
    {"window": 0.7, "gamma_reduced_mass": 2.0, "min_factor": 0.5, "max_factor": 2.0,
     "max_cg_offset": 0.2, "sigma": 0.5, "dead_zone": 0.05},
]  # fmt: skip


def scalar_laws(kind, shared=None, model_of=None):
    """One scalar law per robot, each with its own settings and controller model."""
    laws = []
    for i, settings in enumerate(SETTINGS):
        spec = {"type": kind, "sample_period": PERIOD, **settings, **(shared or {})}
        if kind == "adaptive_ct":
            spec.update(ADAPTATION[i])
        robot = BEARCAT.scaled(mass=1.0 + 0.1 * i, inertia_z=1.0 - 0.05 * i)
        laws.append(make_law(spec, DiffDriveModel(model_of(i, robot) if model_of else robot)))
    return laws


def compare(kind, trajectory, duration, shared=None, model_of=None, delays=None):
    """Run the batch and the scalar loops; assert they agree; (batch law, scalar laws, runs)."""
    laws = scalar_laws(kind, shared, model_of)
    n_s = round(duration / PERIOD)
    noise = np.random.default_rng(3).normal(0.0, 1e-3, (n_s, len(laws), 6))
    start = RobotState(0.3, 0.05, 0.1, 0.0, 0.0)  # off the reference's start
    batch = batch_form(kind).from_laws(laws)
    run = simulate_batch(
        batch_model(PLANTS), batch, trajectory, duration, STEP, np.array(start.as_tuple()[:5]),
        disturbance=DISTURBANCES, measurement_noise=noise, record=delays is None,
        actuation_delay=None if delays is None else np.tile(delays, (n_s, 1)),
    )  # fmt: skip
    results = []
    for i, law in enumerate(laws):
        wrapped = DelayedNoisyLaw(
            law, STEP, noise[:, i], None if delays is None else np.full(n_s, delays[i])
        )
        res = simulate(
            DiffDriveModel(PLANTS[i]), wrapped, trajectory, duration, STEP, start,
            disturbance=DISTURBANCES[i],
        )  # fmt: skip
        results.append(res)
        expected = tracking_metrics(res.t[::RATIO], res.error[::RATIO])
        for j, axis in enumerate(AXES):
            assert run.max_abs[i, j] == pytest.approx(expected[axis]["max_abs"], rel=1e-9)
            assert run.rms[i, j] == pytest.approx(expected[axis]["rms"], rel=1e-9)
        np.testing.assert_allclose(run.final_state[i, :3], res.q[-1], rtol=0, atol=1e-9)
        if delays is not None:
            continue
        rec = run.record
        np.testing.assert_allclose(rec["q"][:, i], res.q[::RATIO], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rec["dq"][:, i], res.dq[::RATIO], rtol=0, atol=1e-9)
        limit = PLANTS[i].max_wheel_torque  # torques to 1e-9 of the motor limit
        np.testing.assert_allclose(rec["tau"][:, i], res.tau_wheels[:-1:RATIO], 0, 1e-9 * limit)
        np.testing.assert_array_equal(rec["saturated"][:, i], res.saturated[:-1:RATIO])
        assert run.effort[i] == pytest.approx(
            np.sum(res.tau_wheels[:-1:RATIO] ** 2) * PERIOD, rel=1e-9
        )
        assert batch.infeasible_reference_seen[i] == law.infeasible_reference_seen
        assert batch.projecting[i] == law.projecting
    assert not np.isfinite(run.failed_at).any()
    return batch, laws, results


def check_estimates(batch, laws):
    """adaptive_ct's state per robot is the scalar law's: theta_hat, covariance, windows."""
    for i, law in enumerate(laws):
        scale = law.scale
        np.testing.assert_allclose(batch.theta[i] / scale, law.theta / scale, rtol=0, atol=1e-9)
        P = law.covariance_matrix  # the inverse of the windows' information: relative to |P|
        np.testing.assert_allclose(batch.covariance_matrix[i], P, 0, 1e-8 * np.abs(P).max())
        assert batch.windows[i] == law.windows


FIGURE = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)


@pytest.mark.parametrize("kind", ["backstepping_ct", "adaptive_ct"])
def test_batch_reproduces_scalar_simulate_on_a_feasible_reference(kind):
    batch, laws, results = compare(kind, FIGURE, 6.0)
    assert any(r.saturated.any() for r in results)  # the SAT path was taken
    if kind == "adaptive_ct":
        check_estimates(batch, laws)
        assert batch.windows.min() >= 3  # every robot closed windows of its own length
        assert len(set(batch.windows)) > 1
        assert batch.infeasible_reference_seen.any()  # d_hat left the reference's d: projected
        assert np.abs(batch.theta - batch.theta_0).max(axis=0).min() > 0.0  # all four moved


@pytest.mark.parametrize("kind", ["backstepping_ct", "adaptive_ct"])
def test_batch_reproduces_scalar_simulate_projecting_an_infeasible_reference(kind):
    """The paper's sinusoid is infeasible: every robot tracks its own projection (FR2-FR3),
    one controller model with the CG on the axle (FR4)."""

    def on_axle(i, robot):
        return dataclasses.replace(robot, cg_offset=0.0) if i == 3 else robot

    batch, laws, _ = compare(kind, Sinusoid(0.01), 5.0, model_of=on_axle)
    assert batch.infeasible_reference_seen.all()
    if kind == "adaptive_ct":
        check_estimates(batch, laws)


@pytest.mark.parametrize(
    "shared", [{"robust": "sigma"}, {"robust": "dead_zone"}, {"freeze": True}], ids=str
)
def test_adaptive_robustness_modes_and_freeze_are_the_scalar_arithmetic(shared):
    batch, laws, _ = compare("adaptive_ct", FIGURE, 3.0, shared)
    check_estimates(batch, laws)
    if shared.get("freeze"):
        np.testing.assert_array_equal(batch.theta, batch.theta_0)


def test_adaptive_with_actuation_delay_reproduces_the_scalar_loop():
    """sweep's latency: commands reach robot i's wheels delays[i] integration steps late."""
    compare("adaptive_ct", FIGURE, 3.0, delays=np.array([0, 1, 3, 6]))


def test_batch_law_from_a_mapping_with_per_robot_values():
    """batch_law: the mapping's settings for every robot, per_robot's where given; the same
    numbers as the batch of the equivalent scalar laws."""
    model = DiffDriveModel(BEARCAT)
    spec = {"type": "adaptive_ct", "sample_period": PERIOD, "k_y": 30.0, "robust": "sigma"}
    law = batch_law(spec, model, 3, {"k_x": np.array([1.0, 2.0, 3.0]), "window": [0.5] * 3})
    assert law.robots == 3 and law.robust == "sigma"
    np.testing.assert_array_equal(law.k_x, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(law.k_y, [30.0] * 3)
    laws = [make_law(dict(spec, k_x=k, window=0.5), model) for k in (1.0, 2.0, 3.0)]
    twin = batch_form("adaptive_ct").from_laws(laws)
    args = (model, law, FIGURE, 1.0, 0.01, np.zeros(5))
    a = simulate_batch(*args)
    b = simulate_batch(*(model, twin, *args[2:]))
    np.testing.assert_array_equal(a.final_state, b.final_state)


def test_bad_settings_are_refused_by_their_spec():
    model = DiffDriveModel(BEARCAT)
    cls = batch_form("backstepping_ct")
    with pytest.raises(ConfigError, match=r"^controller\.k_y: must be <= 10000"):
        cls(model, PERIOD, 2, k_y=[1.0, 2e4])
    with pytest.raises(ConfigError, match=r"^controller\.k_x: expected one value or 2"):
        cls(model, PERIOD, 2, k_x=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match=r"^controller\.lookahead: unknown setting"):
        cls(model, PERIOD, 2, lookahead=0.2)
    with pytest.raises(ConfigError, match=r"^controller\.robust: expected a string"):
        batch_form("adaptive_ct")(model, PERIOD, 2, robust=["none", "sigma"])
    behind = DiffDriveModel(dataclasses.replace(BEARCAT, cg_offset=-0.05))
    with pytest.raises(ConfigError, match=r"^controller\.robot\.cg_offset: .* got -0.05$"):
        cls(behind, PERIOD, 2)
    with pytest.raises(ConfigError, match=r"point_ct' has no batch form"):
        batch_law({"type": "point_ct"}, model, 2)


def test_the_numpy_loop_runs_them_and_auto_does_not_ask_the_kernel():
    """batch_kernel knows only the paper's laws: "auto" takes the numpy loop for these (the
    same numbers), "compiled" is refused naming the law."""
    model = DiffDriveModel(BEARCAT)
    law = batch_law({"type": "backstepping_ct", "sample_period": PERIOD}, model, 2)
    args = (batch_model(PLANTS[:2]), law, FIGURE, 0.5, 0.01, np.zeros(5))
    auto, reference = simulate_batch(*args), simulate_batch(*args, kernel="numpy")
    np.testing.assert_array_equal(auto.final_state, reference.final_state)
    if batch_kernel.numba is None:
        pytest.skip("numba is not installed: nothing compiled to refuse")
    assert "BatchBacksteppingComputedTorque" in batch_kernel.unsupported(law, False)
    with pytest.raises(ConfigError, match=r"^kernel: compiled: the law BatchBackstepping"):
        simulate_batch(*args, kernel="compiled")


def test_a_robot_gets_the_same_numbers_in_any_batch():
    """tune and sweep cut their robots into chunks: a robot's run must not depend on the others
    in its batch (bit for bit), however many projection sub-steps or RLS windows they take."""
    laws = scalar_laws("adaptive_ct")
    noise = np.random.default_rng(5).normal(0.0, 1e-3, (100, len(laws), 6))

    def run(indices):
        batch = batch_form("adaptive_ct").from_laws([laws[i] for i in indices])
        plants = batch_model([PLANTS[i] for i in indices])
        return simulate_batch(
            plants, batch, Sinusoid(0.01), 2.0, 0.01, np.array([0.0, 0.02, 0.1, 0.0, 0.0]),
            disturbance=[DISTURBANCES[i] for i in indices], measurement_noise=noise[:, indices],
        )  # fmt: skip

    whole = run([0, 1, 2, 3])
    for part in ([0, 1], [2, 3], [3], [2, 0]):
        alone = run(part)
        for key in ("final_state", "ise", "max_abs", "effort"):
            np.testing.assert_array_equal(getattr(alone, key), getattr(whole, key)[part])

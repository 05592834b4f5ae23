"""Closed-form stability of the sampled PD loop against a second formulation and the simulator.

The Jury conditions of ``sampled_stability`` are checked against the eigenvalues of the
closed-loop matrix, which is itself checked against the exact ZOH discretization by the matrix
exponential; the limits against small-T asymptotics; and the spectral radius and the limits
against runs of the real digital law on the nonlinear plant (``stability_sweeps``).
"""

import math

import numpy as np
import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PdDigitalComputedTorque
from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.study import sampled_stability as ss
from wmr_controller.study.stability_sweeps import OneSampleDelay, boundary, measured_growth

BEARCAT = robot_from_parameter_file()
RNG = np.random.default_rng(7)
GRID = [  # (kp, kv, T): log-uniform gains, periods 1 ms .. 200 ms
    (10 ** RNG.uniform(-1, 3.5), 10 ** RNG.uniform(-1, 3), 10 ** RNG.uniform(-3, -0.7))
    for _ in range(3000)
]


@pytest.mark.parametrize("delay", [False, True])
def test_closed_loop_matrix_is_the_exact_zoh_discretization(delay):
    for kp, kv, T in GRID[:300]:
        np.testing.assert_allclose(
            ss.closed_loop_matrix(kp, kv, T, delay),
            ss.zoh_discretization(kp, kv, T, delay),
            rtol=1e-9,
            atol=1e-12,
        )


@pytest.mark.parametrize("delay", [False, True])
def test_characteristic_polynomial_is_that_of_the_matrix(delay):
    for kp, kv, T in GRID[:300]:
        A = ss.closed_loop_matrix(kp, kv, T, delay)
        np.testing.assert_allclose(
            np.poly(A), ss.characteristic_polynomial(kp, kv, T, delay), rtol=1e-9, atol=1e-12
        )


@pytest.mark.parametrize("delay", [False, True])
def test_jury_conditions_agree_with_the_eigenvalues(delay):
    checked = {True: 0, False: 0}
    for kp, kv, T in GRID:
        rho = max(abs(np.linalg.eigvals(ss.closed_loop_matrix(kp, kv, T, delay))))
        if abs(rho - 1.0) < 1e-7:
            continue  # numerically on the boundary
        stable = ss.jury_stable(kp, kv, T, delay)
        assert stable == (rho < 1.0), (kp, kv, T, rho)
        checked[stable] += 1
    assert min(checked.values()) > 300  # the grid holds both verdicts in number


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize(("kv", "T"), [(1.0, 0.02), (0.5, 0.02), (5.0, 0.01), (2.0, 0.1)])
def test_kp_limit_is_where_the_spectral_radius_crosses_one(kv, T, delay):
    limit = ss.kp_limit(kv, T, delay)
    assert limit > 0.0
    assert ss.spectral_radius(limit * (1 - 1e-6), kv, T, delay) < 1.0
    assert ss.spectral_radius(limit * (1 + 1e-6), kv, T, delay) > 1.0
    assert ss.spectral_radius(limit, kv, T, delay) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize(("kp", "T"), [(2.0, 0.02), (50.0, 0.02), (10.0, 0.05)])
def test_kv_limits_are_where_the_spectral_radius_crosses_one(kp, T, delay):
    low, high = ss.kv_limits(kp, T, delay)
    assert 0.0 < low < high
    for edge, inside in ((low, 1 + 1e-6), (high, 1 - 1e-6)):
        assert ss.spectral_radius(kp, edge * inside, T, delay) < 1.0
        assert ss.spectral_radius(kp, edge / inside, T, delay) > 1.0


def test_no_delay_limits_are_the_stated_closed_forms():
    """kp T / 2 < kv < 2 / T: kp < 100 for kv = 1 at T = 20 ms, kv < 100 for any kp."""
    assert ss.kp_limit(1.0, 0.02) == pytest.approx(100.0)
    assert ss.kv_limits(2.0, 0.02) == pytest.approx((0.02, 100.0))
    assert ss.spectral_radius(100.0, 1.0, 0.02) == pytest.approx(1.0, abs=1e-12)  # marginal
    assert ss.spectral_radius(2.0, 100.0, 0.02) == pytest.approx(1.0, abs=1e-12)


def test_delay_limits_tend_to_a_third_and_a_half_for_small_periods():
    for T in (1e-3, 1e-4):
        assert ss.kp_limit(1.0, T, delay=True) * T == pytest.approx(2.0 / 3.0, rel=5 * T)
        assert ss.kv_limits(1.0, T, delay=True)[1] * T == pytest.approx(1.0, rel=5 * T)
    assert ss.kp_limit(1.0, 0.02, delay=True) == pytest.approx(33.03, abs=0.01)


def test_no_stable_gain_is_reported_as_none():
    assert ss.kp_limit(60.0, 0.02, delay=True) == 0.0  # kv T >= 1
    assert all(math.isnan(v) for v in ss.kv_limits(700.0, 0.02, delay=True))  # a = 0.14 >= 1/8
    assert not ss.jury_stable(0.0, 1.0, 0.02)  # double pole at z = 1


@pytest.mark.parametrize(("kp", "kv", "T"), [(-1.0, 1.0, 0.02), (1.0, math.nan, 0.02), (1, 1, 0)])
def test_bad_arguments_raise(kp, kv, T):
    with pytest.raises(ConfigError):
        ss.closed_loop_matrix(kp, kv, T)


def test_one_sample_delay_applies_the_previous_command():
    model = DiffDriveModel(BEARCAT)
    law = OneSampleDelay(PdDigitalComputedTorque(model, Gains.create(kp=5.0, kv=2.0), 0.02))
    args = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, 0.2), (0.0,) * 3, (0.0,) * 3]
    first = law.compute(*args)
    assert first.tau_wheels == (0.0, 0.0)
    direct = PdDigitalComputedTorque(model, Gains.create(kp=5.0, kv=2.0), 0.02).compute(*args)
    assert law.compute(*args).tau_wheels == direct.tau_wheels
    law.reset()
    assert law.compute(*args).tau_wheels == (0.0, 0.0)


@pytest.mark.parametrize("axes", ["heading", "full"])
@pytest.mark.parametrize(
    ("kp", "kv", "T", "delay"),
    [(2.0, 1.0, 0.02, False), (90.0, 1.0, 0.02, False), (110.0, 1.0, 0.02, False),
     (10.0, 3.0, 0.1, False), (30.0, 1.0, 0.02, True), (50.0, 1.0, 0.02, True)],
)  # fmt: skip
def test_simulated_growth_is_the_spectral_radius(kp, kv, T, delay, axes):
    measured = measured_growth(BEARCAT, kp, kv, T, delay, axes)
    assert measured == pytest.approx(ss.spectral_radius(kp, kv, T, delay), abs=2e-3)


@pytest.mark.parametrize("delay", [False, True])
def test_simulated_kp_boundary_is_the_closed_form(delay):
    """On the heading axis of the real plant under the real law; friction adds < 1 %."""
    limit = ss.kp_limit(1.0, 0.02, delay)

    def rate(kp):
        return measured_growth(BEARCAT, kp, 1.0, 0.02, delay, "heading")

    found = boundary(rate, 0.5 * limit, 2.0 * limit, tolerance=1e-3)
    assert found == pytest.approx(limit, rel=0.01)


def test_boundary_without_a_crossing_is_nan():
    assert math.isnan(boundary(lambda g: 0.5, 1.0, 2.0))

"""The seeded virtual-time loop of the node cores: the offline simulator when nothing is late,
reproducible, the latency model (the robot leads the reference by v times the odometry's age),
and the predictor's targets on the rig of test/system/test_faults_links.py.

``python -m pytest test/plant/test_virtual_loop.py -s`` prints the tables docs/controllers.md
quotes.
"""

import numpy as np
import pytest

from wmr_controller.runtime.link import LinkSettings
from wmr_controller.sim.closed_loop import run_scenario
from wmr_controller.study.latency_rig import (
    SPEED,
    TIMEOUT,
    TRANSPORT,
    T,
    circle,
    figure_eight,
    run,
)
from wmr_sim.virtual_loop import LoopTiming, run_virtual_loop

TIMEOUTS = {"input_timeout": TIMEOUT, "command_timeout": TIMEOUT}  # as the realtime rig


@pytest.mark.parametrize("kind", ["pd_digital circle", "backstepping_ct figure-eight"])
def test_with_nothing_late_the_loop_is_the_offline_simulator(kind):
    """Phase, transport and compute 0, ideal links: the odometry of t_k is answered at t_k
    and held from t_k, as lockstep does; the prediction (on, latency 0) has a zero horizon."""
    scenario = circle() if kind.startswith("pd") else figure_eight()
    duration = 3.0
    r = run_virtual_loop(scenario, duration, timing=LoopTiming())
    offline = run_scenario(scenario, duration)
    ratio = round(T / scenario.integration_step)
    n = len(r.t_ns)
    assert r.t_ns.tolist() == [k * 20_000_000 for k in range(n)] and n == round(duration / T) + 1
    np.testing.assert_allclose(r.state[:, :2], offline.q[::ratio, :2], atol=1e-9, rtol=0)
    dth = np.angle(np.exp(1j * (r.state[:, 2] - offline.q[::ratio, 2])))
    assert np.max(np.abs(dth)) <= 1e-9
    torques = np.array([tau for *_, tau in r.samples])
    np.testing.assert_allclose(torques[: n - 1], offline.tau_wheels[:-1:ratio], atol=1e-8)
    assert r.controller.predictor.predictions == 0 and r.controller.zero_samples == 0


def test_a_run_is_a_function_of_its_arguments_and_seed():
    link = {"delay": 0.02, "jitter": 0.02, "jitter_distribution": "gaussian", "drop_rate": 0.3}
    a, b = run(circle(), 2.0, link, seed=4), run(circle(), 2.0, link, seed=4)
    assert np.array_equal(a.state, b.state) and a.samples == b.samples
    c = run(circle(), 2.0, link, seed=5)
    assert not np.array_equal(a.state, c.state)


def command_run(command_link: dict, seed: int = 3):
    return run_virtual_loop(
        circle(),
        2.0,
        command_link=LinkSettings(**command_link),
        timing=LoopTiming(0.007, 0.0005, 0.0005),
        seed=seed,
        command_timeout=TIMEOUT,
        input_timeout=TIMEOUT,
    )


def taken_and_refused(r) -> tuple[int, int, int]:
    """(commands the plant took, refused by their stamps, released by the command link but
    still in flight at the end: at most the one transport before the end)."""
    delivered = r.commands_applied + r.commands_stale
    return r.commands_applied, r.commands_stale, r.command_link.counts.released - delivered


@pytest.mark.parametrize("seed", range(4))
def test_duplicated_and_overtaken_commands_are_refused_by_their_stamps(seed):
    """A duplicate carries its original's stamp: of each pair at most one is taken. A
    command overtaken on the link arrives older than the one taken before it: refused. So
    the plant takes each sample's command at most once, in the order sent."""
    plain = command_run({}, seed)
    assert taken_and_refused(plain)[1] == 0
    dup = command_run({"duplicate_rate": 0.3}, seed)
    taken, refused, in_flight = taken_and_refused(dup)
    assert dup.command_link.counts.duplicated > 10 and refused == dup.command_link.counts.duplicated
    assert taken + in_flight == taken_and_refused(plain)[0] + taken_and_refused(plain)[2]
    swapped = command_run({"reorder_rate": 0.3}, seed)
    taken, refused, in_flight = taken_and_refused(swapped)
    # the link holds a message back to release it after the next: each held one is refused
    assert refused == swapped.command_link.counts.held > 5 and 0 <= in_flight <= 1
    assert taken + refused + in_flight == swapped.command_link.counts.released


def test_commands_later_than_command_timeout_never_act():
    """Each command arrives 0.25 s after it was sent, past the plant's 0.2 s timeout: all
    are refused (before stamps were checked, each acted for 0.2 s from its arrival)."""
    r = command_run({"delay": TIMEOUT + 0.05})
    taken, refused, in_flight = taken_and_refused(r)
    assert taken == 0 and refused > 80 and in_flight <= 1


def along_track_lead(r, start):
    """Mean of how far the robot is ahead of the reference along its heading [m]."""
    m = r.window(start)
    e = r.q_d[m, :2] - r.state[m, :2]
    th = r.q_d[m, 2]
    return -float(np.mean(e[:, 0] * np.cos(th) + e[:, 1] * np.sin(th)))


SETTLE, END = 3.0, 6.0  # s: measured over [SETTLE, END), as the rig measures after settling


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.05])
def test_without_prediction_the_robot_leads_by_v_times_the_odometry_age(delay):
    """The controller nulls q_d(t_k) - q(t_k - a): in steady state the robot is ahead of the
    reference by v a along the path, a the odometry's age at use (exact here: delay + two
    transports + where the controller's tick falls in the plant's period, + tick lateness).
    Over phases uniform in [0, T) the mean age is delay + 2 transports + T / 2 (+ the mean
    lateness difference of the two ticks, 0): the figures docs/reliability.md measured."""
    rms, ages = [], []
    for seed in range(8):
        r = run(circle(), END, {"delay": delay}, seed=seed, predict=False)
        age = float(r.odometry_ages(SETTLE).mean())
        lead = along_track_lead(r, SETTLE)
        # the lead is v a; the small sideways part (the paper's laws never correct a lateral
        # error) adds < 2 % to the RMS
        assert abs(lead - SPEED * age) <= 0.02 * SPEED * age + 5e-5, (seed, lead, age)
        e = r.position_rms(SETTLE)
        assert lead - 5e-5 <= e <= 1.02 * lead + 5e-5
        rms.append(e)
        ages.append(age)
    model = SPEED * (delay + 2 * TRANSPORT + T / 2)
    # the mean over 8 uniform phases: within 3 standard errors (T / sqrt(12 * 8)) of v T
    margin = 1.02 * SPEED * 3 * T / np.sqrt(12 * 8) + 1e-4
    print(f"\ndelay {delay * 1e3:.0f} ms: RMS {np.mean(rms) * 1e3:.2f} mm, model {model * 1e3:.2f}")
    assert abs(np.mean(rms) - model) <= margin


def test_without_prediction_the_error_grows_with_the_drop_rate():
    """A lost odometry makes the one in use a period older: at a drop rate p the mean age
    grows by T p / (1 - p) (20 ms at 50 %, 80 ms at 80 %), and the lead with it. At 80 %
    the watchdog trips (10 losses in a row: p^10 = 11 % of the samples) and the robot coasts
    behind for a while, so there only the order is asserted."""
    extra = []
    for seed in range(8):
        runs = {
            p: run(circle(), END, {"drop_rate": p}, seed=seed, predict=False) for p in (0, 0.5, 0.8)
        }
        e = {p: r.position_rms(SETTLE) for p, r in runs.items()}
        age = {p: float(r.odometry_ages(SETTLE).mean()) for p, r in runs.items()}
        extra.append(age[0.5] - age[0])
        # the error: v times the mean age, within 25 % (the loop filters a fluctuating age)
        assert abs(e[0.5] - SPEED * age[0.5]) <= 0.25 * SPEED * age[0.5], (seed, e, age)
        assert e[0.5] - e[0] >= 0.5 * SPEED * (age[0.5] - age[0]), (seed, e, age)
        assert e[0] < e[0.5] < e[0.8], (seed, e)
    # the ages: the model T p / (1 - p) = T at 50 %. One run's mean over 150 samples spreads by
    # about 0.2 T (run lengths of losses, std 1.4 T, correlated over ~2 samples), 8 runs' by 0.07 T
    assert np.mean(extra) == pytest.approx(T, abs=0.3 * T), extra


ROWS = {  # label: (links, controller model off by 20 %, target RMS [m])
    "ideal link": ({}, False, 0.5e-3),
    "delay 20 ms": ({"delay": 0.02}, False, 1e-3),
    "delay 100 ms": ({"delay": 0.1}, False, 3e-3),
    "drop 50 %": ({"drop_rate": 0.5}, False, 2e-3),
    "delay 50 ms, model mass/inertia +20 %": ({"delay": 0.05}, True, 3e-3),
}
LAWS = {  # law: (scenario, duration, measured from)
    "pd_digital circle": (circle, END, SETTLE),
    "backstepping_ct figure-eight": (figure_eight, 12.0, 5.0),
}
SEEDS = range(5)


@pytest.mark.slow("the prediction's targets over long virtual runs: tens of seconds")
@pytest.mark.parametrize("law", sorted(LAWS))
def test_prediction_meets_the_targets(law):
    make, duration, start = LAWS[law]
    print(f"\n{law}: true position error RMS [mm], {len(SEEDS)} seeds: min-max")
    print("| link (both directions) | without prediction | with prediction | target |")
    for label, (link, mismatch, target) in ROWS.items():
        scenario = make(mismatch)
        on = [run(scenario, duration, link, seed=s).position_rms(start) for s in SEEDS]
        off = [
            run(scenario, duration, link, seed=s, predict=False).position_rms(start) for s in SEEDS
        ]
        print(
            f"| {label} | {1e3 * min(off):.2f}-{1e3 * max(off):.2f} | "
            f"{1e3 * min(on):.3f}-{1e3 * max(on):.3f} | <= {1e3 * target:g} |"
        )
        assert max(on) <= target, (label, on)
        assert max(on) < min(off), (label, on, off)

"""``sweep``: the batched loop's delays and per-step metrics against the scalar ``simulate``, the
distribution file, the per-variation draws, the aggregation, worst cases that ``experiment``
reproduces, and the command line (one-line errors, a previous result kept on bad input)."""

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.laws.base import Gains
from wmr_controller.laws.paper import PdDigitalComputedTorque, PidComputedTorque
from wmr_controller.laws.paper_batch import batch_from_laws, make_batch_law
from wmr_controller.model.dynamics import DiffDriveModel, batch_model
from wmr_controller.model.integrator import RobotState
from wmr_controller.model.robot_file import robot_from_parameter_file
from wmr_controller.reference.flat import FigureEight
from wmr_controller.reference.paper import Hold
from wmr_controller.sim.batch import simulate_batch
from wmr_controller.sim.closed_loop import run_scenario, simulate
from wmr_controller.sim.loop_effects import DelayedNoisyLaw, delay_steps, noise_sequence
from wmr_controller.sim.scenario import load_scenario, parse_scenario
from wmr_controller.tools import experiment
from wmr_controller.tools import sweep as cli
from wmr_controller.tuning import sweep_file, sweep_report, sweep_run, variations

BEARCAT = robot_from_parameter_file()
PERIOD, STEP = 0.02, 0.005  # 4 RK4 steps per sample
EXAMPLE = CONFIG_DIR / "sweeps" / "bearcat_robustness.yaml"
PLANTS = [  # wheel radius and motor limit vary too: the sweep's quantities the old tests lacked
    BEARCAT,
    dataclasses.replace(
        BEARCAT, mass=170.0, cg_offset=0.13, wheel_radius=0.98 * BEARCAT.wheel_radius
    ),
    dataclasses.replace(
        BEARCAT,
        wheel_radius=1.03 * BEARCAT.wheel_radius,
        max_wheel_torque=0.4 * BEARCAT.max_wheel_torque,
    ),
]
DISTURBANCES = [(0.0, 0.0, 0.0), (1.5, -2.0, 0.3), (-1.0, 0.5, -0.4)]
GAINS = [
    ((2.0,) * 3, (1.0,) * 3),
    ((20.0, 5.0, 30.0), (8.0, 3.0, 10.0)),
    ((400.0, 60.0, 90.0), (40.0, 15.0, 20.0)),
]
SHORT = """\
name: short_case
robot: bearcat_iii.yaml
controller:
  type: pd_digital
  sample_period: 0.02
  gains: {x: {p: 4.0, d: 4.0}, y: {p: 4.0, d: 4.0}, theta: {p: 4.0, d: 4.0}}
trajectory: {type: figure_eight, size: 2.0, peak_speed: 0.5}
duration: 3.0
metrics_from: 0.5
initial_state: {x: 0.07071068, y: 0.07071068, theta: 0.78539816, v: 0.0, omega: 0.0}
"""
DISTRIBUTION = """\
count: 24
seed: 3
integration_step: 0.005
chunk_size: 10
worst_cases: 2
vary:
  mass: {uniform: [-0.2, 0.2]}
  inertia_z: {uniform: [-0.2, 0.2]}
  cg_offset: {normal: [0.0, 0.02], clip: [-0.04, 0.04]}
  wheel_radius: {uniform: [-0.03, 0.03]}
  max_wheel_torque: {uniform: [-0.6, 0.0]}
  wheel_viscous_friction: {uniform: [-0.5, 0.5]}
  disturbance_fx: {uniform: [-2.0, 2.0]}
  disturbance_mz: {uniform: [-0.5, 0.5]}
  initial_x: {normal: [0.0, 0.05]}
  initial_theta: {uniform: [-0.1, 0.1]}
  noise_position: {uniform: [0.0, 0.002]}
  noise_rate: {constant: 0.002}
  latency: {uniform: [0.0, 0.03]}
  sample_jitter: {uniform: [0.0, 0.015]}
"""


@pytest.fixture
def files(tmp_path):
    scenario = tmp_path / "short_case.yaml"
    scenario.write_text(SHORT)
    dist = tmp_path / "dist.yaml"
    dist.write_text(DISTRIBUTION)
    return scenario, dist


def scalar_laws(kind):
    out = []
    for i, (kp, kv) in enumerate(GAINS):
        model = DiffDriveModel(BEARCAT.scaled(mass=1.0 + 0.1 * i))
        gains = Gains.create(kp, kv, (1.0, 2.0, 3.0))
        if kind == "pid_ct":
            out.append(PidComputedTorque(model, gains, PERIOD, integral_limit=0.05))
        else:
            out.append(PdDigitalComputedTorque(model, gains, PERIOD))
    return out


# ---- the batched loop with delays, per-robot radius and motor limit ---------------------------
@pytest.mark.parametrize("kind", ["pd_digital", "pid_ct"])
def test_batch_delays_reproduce_scalar_simulate(kind):
    """Robot i of the batch = simulate with DelayedNoisyLaw (applied step by step) around the
    scalar law: same plant (radius, motor limit), disturbance, noise and delay schedule."""
    duration, metrics_from = 3.0, 0.4
    traj = FigureEight(size=2.0, peak_speed=0.5, cg_offset=BEARCAT.cg_offset)
    n_s, ratio = round(duration / PERIOD), round(PERIOD / STEP)
    delays = np.stack(
        [
            delay_steps(0.0, 0.0, 0, n_s + 1, STEP, ratio),  # no delay
            delay_steps(0.01, 0.0, 0, n_s + 1, STEP, ratio),  # 2 steps: inside the sample
            delay_steps(0.03, 0.015, 7, n_s + 1, STEP, ratio),  # 6 steps + 0..3: beyond T
        ],
        axis=1,
    )
    noise = np.stack(
        [noise_sequence([1e-3, 1e-3, 2e-3, 3e-3, 3e-3, 5e-3], s, n_s + 1) for s in (1, 2, 3)],
        axis=1,
    )
    start = RobotState(0.3, 0.05, 0.1, 0.0, 0.0)
    laws_ = scalar_laws(kind)
    run = simulate_batch(
        batch_model(PLANTS),
        batch_from_laws(laws_),
        traj,
        duration,
        STEP,
        np.array(start.as_tuple()[:5]),
        disturbance=DISTURBANCES,
        measurement_noise=noise,
        metrics_from=metrics_from,
        actuation_delay=delays[:n_s],
    )
    assert len(set(np.ptp(delays, axis=0))) > 1 and delays[:, 2].min() > ratio
    for i, law in enumerate(laws_):
        wrapped = DelayedNoisyLaw(law, STEP, noise[:, i], delays[:, i])
        res = simulate(
            DiffDriveModel(PLANTS[i]),
            wrapped,
            traj,
            duration,
            STEP,
            start,
            disturbance=DISTURBANCES[i],
        )
        np.testing.assert_allclose(run.final_state[i, :3], res.q[-1], rtol=0, atol=1e-9)
        expected = res.sample_metrics(PERIOD, metrics_from)  # at the samples, as experiment
        for j, axis in enumerate(AXES):
            e = expected[axis]
            assert run.ise[i, j] == pytest.approx(e["ise"], rel=1e-9, abs=1e-15)
            assert run.max_abs[i, j] == pytest.approx(e["max_abs"], rel=1e-9)
            assert run.rms[i, j] == pytest.approx(e["rms"], rel=1e-9)
            assert run.error_min[i, j] == pytest.approx(e["min"], rel=1e-9, abs=1e-12)
            assert run.error_max[i, j] == pytest.approx(e["max"], rel=1e-9, abs=1e-12)
        kept = (np.arange(len(res.t) - 1) // ratio * ratio * STEP) >= metrics_from - 1e-12
        effort = np.sum(res.tau_wheels[:-1][kept] ** 2) * STEP  # the torques the wheels got
        assert run.effort[i] == pytest.approx(effort, rel=1e-9)
    assert np.any(run.saturated_fraction[2] > 0)  # the weak motor of plant 2 clipped


def test_latency_delays_a_saturated_pull_by_exactly_that_time():
    """Reference 100 m ahead, kp 50: full torque from the first command on. With latency L
    the robot stays at rest for L, then runs x(t - L) of m_v dv/dt = 2 tau_max / r - f v."""
    model = DiffDriveModel(BEARCAT)
    force, f, m_v = (
        2 * BEARCAT.max_wheel_torque / BEARCAT.wheel_radius,
        model.f_wheel,
        model.reduced_mass,
    )

    def x(t):
        return 0.0 if t <= 0 else force / f * (t - m_v / f * (1.0 - math.exp(-f * t / m_v)))

    latencies = [0.0, 0.005, 0.035]  # steps of 1 ms: 0, 5, 35 (beyond T)
    h, T, duration = 0.001, 0.02, 1.0
    n_s = round(duration / T)
    delays = np.stack([delay_steps(lat, 0.0, 0, n_s, h, 20) for lat in latencies], axis=1)
    law = make_batch_law(
        "pd_digital", model, [[50.0, 0.0, 0.0]] * 3, [[0.0] * 3] * 3, sample_period=T
    )
    run = simulate_batch(
        model, law, Hold([100.0, 0.0, 0.0]), duration, h, np.zeros(5), actuation_delay=delays
    )
    for i, lat in enumerate(latencies):
        assert run.final_state[i, 0] == pytest.approx(x(duration - lat), rel=1e-9)
        scalar = PdDigitalComputedTorque(model, Gains.create([50.0, 0, 0], 0.0), T)
        res = simulate(
            model,
            DelayedNoisyLaw(scalar, h, None, delays[:, i]),
            Hold([100.0, 0.0, 0.0]),
            duration,
            h,
        )
        assert res.q[-1, 0] == pytest.approx(x(duration - lat), rel=1e-9)
        assert np.all(res.q[: round(lat / h) + 1, 0] == 0.0)  # at rest until the first command


def test_delay_schedule_bounds_and_order():
    h, ratio = 0.001, 20
    d = delay_steps(0.0042, 0.0109, 5, 5000, h, ratio)
    assert d.min() == 4 and d.max() == 4 + 11  # every value of {4, ..., 15} is drawn
    assert set(np.unique(d)) == set(range(4, 16))
    arrival = np.arange(5000) * ratio + d
    assert np.all(np.diff(arrival) > 0)  # in order
    with pytest.raises(ConfigError, match=r"jitter: .* below the sample period"):
        delay_steps(0.0, 0.02, 5, 10, h, ratio)
    bad = np.zeros((10, 1), dtype=int)
    bad[3] = 25  # arrives after the next one
    law = make_batch_law("pd_digital", DiffDriveModel(BEARCAT), [[1.0] * 3], [[1.0] * 3])
    with pytest.raises(ConfigError, match="arrive in order"):
        simulate_batch(
            DiffDriveModel(BEARCAT), law, Hold([0, 0, 0]), 0.2, h, np.zeros(5), actuation_delay=bad
        )


# ---- the distribution file and the draws ------------------------------------------------------
def test_example_distribution_loads_and_names_its_scenarios():
    spec = sweep_file.load_spec(EXAMPLE)
    assert spec.count >= 1000 and set(spec.vary) >= {"mass", "latency", "sample_jitter"}
    for name in spec.scenarios:
        sweep_run.prepare_case(load_scenario(name), spec, name)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"strict": True, "vary": {"weight": {"uniform": [0, 1]}}},
            r"^vary\.weight: unknown quantity",
        ),
        (
            {"vary": {"mass": {"normal": [0.0, 0.1]}}},
            r"^vary\.mass: every value must keep mass > 0",
        ),
        ({"vary": {"mass": {"uniform": [-1.0, 0.1]}}}, r"^vary\.mass: every value must keep"),
        ({"vary": {"mass": {"uniform": [0.2, 0.1]}}}, r"^vary\.mass\.uniform: expected lo <= hi"),
        ({"vary": {"mass": {"uniform": [0.0, 0.1], "clip": [0, 1]}}}, r"^vary\.mass\.clip: only"),
        ({"strict": True, "vary": {"mass": {"beta": [1, 2]}}}, r"^vary\.mass\.beta: unknown"),
        ({"vary": {"latency": {"uniform": [-0.01, 0.0]}}}, r"^vary\.latency: .* >= 0"),
        (
            {"vary": {"latency": {"uniform": [0.0, 0.001]}}},
            r"^vary\.latency: every value rounds to 0",
        ),
        ({"count": 0}, r"^count: must be >= 1"),
        ({"count": 2.5}, r"^count: expected an integer"),
        ({"seed": -1}, r"^seed: must be >= 0"),
        ({"strict": True, "colour": 1}, r"^colour: unknown sweep key"),
        ({"rank_by": "nope"}, r"^rank_by: unknown"),
        ({"chunk_size": 0}, r"^chunk_size: must be >= 1"),
    ],
)
def test_bad_distribution_names_the_field(change, message):
    data = yaml.safe_load(DISTRIBUTION)
    data.update(change)
    with pytest.raises(ConfigError, match=message):
        sweep_file.parse_spec(data)


def test_jitter_must_stay_below_each_scenarios_sample_period(files):
    scenario, _ = files
    data = yaml.safe_load(DISTRIBUTION)
    data["vary"]["sample_jitter"] = {"uniform": [0.0, 0.02]}
    with pytest.raises(ConfigError, match=r"^vary\.sample_jitter: up to 0.02 s must stay below"):
        sweep_run.prepare_case(load_scenario(scenario), sweep_file.parse_spec(data), "short")


def test_a_chunk_too_large_for_memory_is_refused(files):
    scenario, _ = files  # 3 s at T = 20 ms: 151 samples x 56 bytes per variation
    data = dict(yaml.safe_load(DISTRIBUTION), count=10**6, chunk_size=200_000)
    with pytest.raises(ConfigError, match=r"^chunk_size: 200000 variations of short hold 1\.6 GiB"):
        sweep_run.prepare_case(load_scenario(scenario), sweep_file.parse_spec(data), "short")


def test_a_variation_is_the_same_whatever_the_chunk_it_is_drawn_in():
    spec = sweep_file.parse_spec(yaml.safe_load(DISTRIBUTION))
    whole, part = (
        variations.draw(spec.seed, spec.vary, 0, 20),
        variations.draw(spec.seed, spec.vary, 7, 12),
    )
    for key in whole:
        np.testing.assert_array_equal(whole[key][7:12], part[key])
    other = sweep_file.parse_spec(dict(yaml.safe_load(DISTRIBUTION), seed=4))
    assert not np.array_equal(variations.draw(other.seed, other.vary, 0, 20)["mass"], whole["mass"])


def test_draws_follow_their_distributions():
    """Uniform: within bounds with the uniform's mean and variance; normal clipped at its
    bounds; constant: exactly; tolerances 5 standard errors of n = 4000."""
    data = yaml.safe_load(DISTRIBUTION)
    spec = sweep_file.parse_spec(data)
    u = variations.draw(spec.seed, spec.vary, 0, 4000)
    n = 4000
    m = u["mass"]
    assert m.min() >= -0.2 and m.max() <= 0.2
    assert abs(m.mean()) < 5 * 0.4 / math.sqrt(12 * n)
    var, mu4 = 0.4**2 / 12, 0.4**4 / 80  # uniform on a width of 0.4
    assert abs(m.var() - var) < 5 * math.sqrt((mu4 - var**2) / n)
    c = u["cg_offset"]  # normal(0, 0.02) clipped at 2 std: P(|X| > 2 std) lands on the bounds
    assert c.min() == -0.04 and c.max() == 0.04
    p = 1.0 - math.erf(2.0 / math.sqrt(2.0))
    assert abs(np.mean(np.abs(c) == 0.04) - p) < 5 * math.sqrt(p * (1 - p) / n)
    assert np.all(u["noise_rate"] == 0.002) and np.all(u["wheel_separation"] == 0.0)
    assert len(np.unique(u["noise_seed"])) == n


# ---- aggregation and worst cases ---------------------------------------------------------------
def test_wilson_bound_matches_scipy():
    stats = pytest.importorskip("scipy.stats")
    for k, n in ((0, 100), (3, 1000), (50, 60), (0, 10**6)):
        ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.90, method="wilson")
        assert sweep_report.wilson_upper(k, n) == pytest.approx(ci.high, rel=1e-9)


def run_sweep(files, tmp_path, *extra):
    scenario, dist = files
    out = tmp_path / "out"
    argv = [str(scenario), "--distribution", str(dist), "--output", str(out), "--quiet", *extra]
    assert cli.main(argv) == 0
    return out, json.loads((out / "report.json").read_text())


def test_report_quantiles_chunks_and_worst_cases_reproduced_by_experiment(files, tmp_path):
    out, report = run_sweep(files, tmp_path, "--in-process")
    scenario, dist = files
    spec = sweep_file.load_spec(dist)
    case = sweep_run.prepare_case(load_scenario(scenario), spec, "short")
    one_batch = sweep_run.evaluate_chunk((case, spec, 0, spec.count))  # a second cut: one chunk
    r = report["scenarios"][0]
    failed = np.isfinite(one_batch["failed_at"])
    assert r["variations"] == 24 and r["failures"] == int(failed.sum())
    for name in ("max_position", "rms_y", "max_abs_theta"):
        values = one_batch[name][~failed]
        assert r["stats"][name]["q0.99"] == pytest.approx(np.quantile(values, 0.99), rel=1e-12)
        assert r["stats"][name]["max"] == pytest.approx(values.max(), rel=1e-12)
    fa, mp = one_batch["failed_at"], one_batch["max_position"]
    expected = sorted(range(24), key=lambda j: (0, fa[j], j) if failed[j] else (1, -mp[j], j))
    assert [w["variation"] for w in r["worst"]] == expected[:2]
    assert len(r["worst"]) == 2 and (out / "hist_short_case.png").stat().st_size > 1000
    assert (out / "worst_short_case.png").is_file()
    for w in r["worst"]:
        path = out / w["file"]
        run_dir = tmp_path / f"exp{w['rank']}"
        assert experiment.main([str(path), "--output", str(run_dir), "--no-plots"]) == 0
        metrics = json.loads((run_dir / "metrics.json").read_text())["metrics"]
        for axis in AXES:
            for key in ("max_abs", "rms", "ise", "min", "max"):
                assert metrics[axis][key] == pytest.approx(
                    w["metrics"][axis][key], rel=1e-9, abs=1e-14
                )
        res = run_scenario(load_scenario(path))
        stride = round(res.control_period / res.integration_step)
        t, error = res.t[::stride], res.error[::stride]  # the samples, as experiment
        keep = t >= load_scenario(path).metrics_from - 1e-12
        assert np.max(np.hypot(*error[keep, :2].T)) == pytest.approx(w["max_position"], rel=1e-9)
        text = path.read_text()
        assert "measurement_noise" in text and "actuation_delay" in text  # the loop effects too
        assert w["experiment_check"]["max_rel_diff"] < 1e-9


def test_failed_worst_case_fails_in_experiment_at_the_same_sample(files, tmp_path):
    """kp 300, kv 1 at T = 20 ms is outside the sampled PD's stability region (test_batch):
    every variation fails; experiment's error on a worst case leaves the bound then too."""
    scenario, dist = files
    scenario.write_text(SHORT.replace("p: 4.0, d: 4.0", "p: 300.0, d: 1.0"))
    dist.write_text(DISTRIBUTION + "error_bound: 0.15\n")
    out, report = run_sweep(files, tmp_path, "--in-process", "--no-plots", "--count", "6")
    r = report["scenarios"][0]
    assert r["failures"] == 6 and r["stats"]["max_position"] is None
    w = r["worst"][0]
    sc = load_scenario(out / w["file"])
    res = run_scenario(sc)
    ratio = round(0.02 / sc.integration_step)
    e = res.error[::ratio]
    beyond = (np.hypot(e[:, 0], e[:, 1]) > r["error_bound"]) | (np.abs(e[:, 2]) > r["error_bound"])
    assert res.t[::ratio][np.argmax(beyond)] == pytest.approx(w["failed_at"])
    assert w["experiment_check"]["failed_at"] == pytest.approx(w["failed_at"])


def test_params_file_replaces_the_law_and_gains(files, tmp_path):
    scenario, dist = files
    params = tmp_path / "tuned.yaml"
    gains = {a: {"p": 30.0, "d": 9.0, "i": 0.5} for a in AXES}
    params.write_text(
        yaml.safe_dump(
            {
                "ct_controller": {
                    "ros__parameters": {
                        "controller_type": "pid_ct",
                        "sample_period": 0.02,
                        "gains": gains,
                    }
                }
            }
        )
    )
    out, report = run_sweep(files, tmp_path, "--in-process", "--no-plots", "--params", str(params))
    assert report["scenarios"][0]["law"] == "pid_ct"
    written = yaml.safe_load((out / report["scenarios"][0]["worst"][0]["file"]).read_text())
    assert written["controller"]["type"] == "pid_ct"  # the scenario's gain vocabulary:
    assert written["controller"]["gains"] == gains  # ct_controller's (ros2_control's pid)


def test_help_and_bad_input_are_one_line_and_keep_the_previous_result(files, tmp_path, capsys):
    scenario, dist = files
    out, first = run_sweep(files, tmp_path, "--in-process", "--no-plots")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0 and "--distribution" in capsys.readouterr().out
    bad_dist = tmp_path / "bad.yaml"
    bad_dist.write_text(DISTRIBUTION.replace("count: 24", "count: -3"))
    base = [str(scenario), "--output", str(out), "--in-process"]
    for argv in (
        [*base, "--distribution", str(bad_dist)],
        [*base, "--distribution", str(dist), "--workers", "2"],
        [*base, "--distribution", str(dist), "--count", "x"],
        [*base, "--distribution", "missing.yaml"],
        [*base, "--distribution", str(dist), "--params", str(dist)],
        ["missing_scenario.yaml", "--distribution", str(dist), "--output", str(out)],
        [str(scenario), "--distribution", str(dist)],
    ):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("sweep: ") and err.count("\n") == 1 and "Traceback" not in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    elsewhere = tmp_path / "notes"
    elsewhere.mkdir()
    (elsewhere / "mine.txt").write_text("keep me")
    assert (
        cli.main(
            [str(scenario), "--distribution", str(dist), "--output", str(elsewhere), "--in-process"]
        )
        == 2
    )
    assert "holds no sweep report.json" in capsys.readouterr().err
    assert (elsewhere / "mine.txt").read_text() == "keep me"


def test_laws_without_a_batch_form_are_refused(tmp_path):
    path = CONFIG_DIR / "controllers" / "figure_eight_point_ct.yaml"
    spec = sweep_file.parse_spec(yaml.safe_load(DISTRIBUTION))
    with pytest.raises(ConfigError, match="has no batch form and cannot be swept"):
        sweep_run.prepare_case(load_scenario(path), spec, "point")


def test_scenario_loop_effect_keys_are_checked(files):
    scenario, _ = files
    data = yaml.safe_load(SHORT)
    data["actuation_delay"] = {"latency": 0.01, "jitter": 0.03, "seed": 1}
    with pytest.raises(ConfigError, match=r"^actuation_delay\.jitter: .* below the sample period"):
        parse_scenario(data)
    data["actuation_delay"] = {"latency": 0.01, "seed": -1}
    with pytest.raises(ConfigError, match=r"^actuation_delay\.seed: must be >= 0, got -1"):
        parse_scenario(data)
    data.pop("actuation_delay")
    data["measurement_noise"] = {"std": [0.1] * 5, "seed": 1}
    with pytest.raises(ConfigError, match=r"^measurement_noise\.std: expected 6 values"):
        parse_scenario(data)


BOMB = 'a: &a ["x","x","x","x","x","x","x","x","x","x"]\n' + "".join(
    f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (BOMB, "is refused"),
        (b"\xff\xfe\x00garbage", "not a UTF-8 text file"),
        ("", "expected a mapping"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("count: [1\n", "not valid YAML at line"),
        ("count: 10\nseed: 0\nvary: {mass: {uniform: [.nan, 0.1]}}\n", "must be finite"),
        ("count: 10\nseed: 0\nvary: []\n", "vary: expected a mapping"),
        ("count: 10\nseed: 0\nvary: {mass: 0.1}\n", "vary.mass: expected a mapping"),
    ],
)
def test_hostile_distribution_files_are_one_line(files, tmp_path, capsys, content, message):
    scenario, _ = files
    bad = tmp_path / "hostile.yaml"
    bad.write_bytes(content if isinstance(content, bytes) else content.encode())
    argv = [str(scenario), "--distribution", str(bad), "--output", str(tmp_path / "o")]
    assert cli.main([*argv, "--in-process"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sweep: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()

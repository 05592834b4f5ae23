"""The stability section of docs/reproduction.md: the sampled PD loop's closed-form limits
(``sampled_stability``) next to the limits found on the nonlinear simulator
(``stability_sweeps``) and to the paper's digital runs."""

from __future__ import annotations

import dataclasses

from wmr_controller.study import sampled_stability as ss
from wmr_controller.study.reproduction_figures import stability_figure
from wmr_controller.study.reproduction_format import g3, max_abs, table
from wmr_controller.study.stability_sweeps import OneSampleDelay, boundary, measured_growth

PAPER_SETTINGS = (  # (kp, kv, what the paper says), T = 20 ms
    (2.0, 1.0, "the best digital gains"),
    (50.0, 1.0, "raising kp helps up to 50"),
    (100.0, 1.0, "unstable, very high errors"),
    (2.0, 100.0, "does not improve the results"),
)
# (limit, fixed gain, T, also on the full robot)
BOUNDARIES = (
    ("kp", 1.0, 0.02, True),
    ("kp", 0.5, 0.02, False),
    ("kp", 2.0, 0.02, False),
    ("kp", 1.0, 0.01, False),
    ("kp", 1.0, 0.05, True),
    ("kv", 2.0, 0.02, True),
    ("kv", 2.0, 0.05, False),
)
SWEEP_KP = (2.0, 10.0, 50.0, 100.0, 110.0, 150.0)
FIGURE_KP = tuple(float(k) for k in range(10, 170, 10))


def rho_text(rho: float) -> str:
    """A spectral radius to 4 decimals (3 significant digits would round 1.001 to 1)."""
    return f"{rho:.4f}"


def _formula(limit, fixed, period, delay):
    if limit == "kp":
        return ss.kp_limit(fixed, period, delay)
    return ss.kv_limits(fixed, period, delay)[1]


def _measured(robot, limit, fixed, period, delay, axes):
    guess = _formula(limit, fixed, period, delay)

    def rate(gain):
        kp, kv = (gain, fixed) if limit == "kp" else (fixed, gain)
        return measured_growth(robot, kp, kv, period, delay, axes)

    return boundary(rate, 0.5 * guess, 2.0 * guess)


def _boundary_rows(robot):
    """Table rows and the largest relative deviation of a run's boundary from its formula."""
    rows, deviation = [], {False: 0.0, True: 0.0}
    for limit, fixed, period, full in BOUNDARIES:
        other = "kv" if limit == "kp" else "kp"
        cells = [f"{limit} max", f"{other} = {g3(fixed)}, T = {g3(period * 1e3)} ms"]
        for delay in (False, True):
            formula = _formula(limit, fixed, period, delay)
            found = [
                _measured(robot, limit, fixed, period, delay, axes)
                for axes in (("heading", "full") if full else ("heading",))
            ]
            deviation[delay] = max(deviation[delay], *(abs(f / formula - 1.0) for f in found))
            cells += [g3(formula), *(g3(f) for f in found), *([] if full else ["-"])]
        rows.append(cells)
    return rows, deviation


def _frictionless(robot):
    """Boundaries without wheel friction: (formula, heading-axis run) for three limits."""
    still = dataclasses.replace(robot, wheel_viscous_friction=0.0)
    cases = (("kp", 1.0, 0.02, True), ("kv", 2.0, 0.05, False), ("kv", 2.0, 0.05, True))
    return [(_formula(*c), _measured(still, *c, "heading")) for c in cases]


def _sweep_rows(runs):
    rows = []
    for kp in SWEEP_KP:
        cells = [g3(kp)]
        for wrap in (None, OneSampleDelay):
            r = (
                runs.run("pd_digital_case1", kp=kp, wrap=wrap)
                if wrap
                else runs.run("pd_digital_case1", kp=kp)
            )
            late = r.t >= r.t[-1] - 2.0
            cells += [
                rho_text(ss.spectral_radius(kp, 1.0, 0.02, wrap is not None)),
                g3(max_abs(r.error[:, 0])),
                g3(max_abs(r.error[late, 0])),
                g3(max_abs(r.error[late, 2])),
            ]
        rows.append(cells)
    return rows


def _figure_data(robot):
    formula, simulated = {}, {}
    for label, delay in (("no delay", False), ("one-sample delay", True)):
        formula[label] = [ss.spectral_radius(kp, 1.0, 0.02, delay) for kp in FIGURE_KP]
        simulated[label] = [measured_growth(robot, kp, 1.0, 0.02, delay) for kp in FIGURE_KP]
    return list(FIGURE_KP), formula, simulated, 0.02, 1.0


BOUNDARY_HEAD = [
    "limit",
    "at",
    "no delay: formula",
    "heading-axis runs",
    "full-robot runs",
    "1-sample delay: formula",
    "heading-axis runs",
    "full-robot runs",
]
SWEEP_HEAD = [
    "kp",
    "rho",
    "max abs e_x",
    "max abs e_x, last 2 s",
    "max abs e_theta, last 2 s",
    "delay: rho",
    "delay: max abs e_x",
    "delay: e_x, last 2 s",
    "delay: e_theta, last 2 s",
]

MODEL_TEXT = [  # the sampled double integrator and its Jury conditions
    "**Model.** With an exact model, computed torque leaves on every admissible error "
    "coordinate a double integrator driven by the feedback. The digital law computes "
    "u_k = kp e + kv de at t_k and holds it. Without delay (our simulator, and the ROS "
    "lockstep: the command computed from the odometry at t_k is applied over "
    "[t_k, t_k + T)): e'' = -u_k on [t_k, t_k + T). With one sample of computation delay, "
    "u_{k-1} is applied instead. With a = kp T^2 / 2 and b = kv T:",
    "",
    "    no delay:  A = [[1 - a, T - bT/2], [-kp T, 1 - b]]",
    "               P(z) = z^2 - (2 - a - b) z + 1 - b + a",
    "    Jury:      P(1) = 2a > 0,  P(-1) = 4 - 2b > 0,  P(0) < 1",
    "               <=>   kp T / 2 < kv < 2 / T",
    "    delay:     P(z) = z^3 - 2 z^2 + (1 + a + b) z + (a - b)",
    "    Jury:      binding 1 - (a - b)^2 > |1 + 3a - b|   <=>   (b - a)^2 < b - 3a",
    "               kp < (2 kv T - 3 + sqrt(9 - 8 kv T)) / T^2 ~ 2 kv / (3T),  kv < ~1 / T",
    "",
]


def _paper_settings_rows() -> list[list[str]]:
    """kp, kv, what the paper said, and the spectral radius without and with a delay."""
    rows = []
    for kp, kv, said in PAPER_SETTINGS:
        cells = [g3(kp), g3(kv), said]
        for delay in (False, True):
            rho = ss.spectral_radius(kp, kv, 0.02, delay)
            verdict = (
                "stable"
                if ss.jury_stable(kp, kv, 0.02, delay)
                else ("marginal" if abs(rho - 1.0) < 1e-9 else "unstable")
            )
            cells += [f"{rho_text(rho)} ({verdict})"]
        rows.append(cells)
    return rows


def stability_section(runs, figures) -> str:
    robot = runs.scenario("pd_digital_case1").plant
    if figures.drawing:
        link = figures.add("stability", stability_figure, *_figure_data(robot))
    else:
        link = figures.add("stability", None)
    settings = _paper_settings_rows()
    boundary_rows, deviation = _boundary_rows(robot)
    still = "; ".join(f"{f:.4g} against {m:.4g}" for f, m in _frictionless(robot))
    case4 = {
        kp: max_abs(runs.run(stem).error[:, 0])
        for kp, stem in (
            (2, "pd_digital_case4"),
            (50, "pd_digital_case4_kp50"),
            (100, "pd_digital_case4_kp100"),
        )
    }
    sweep = {kp: max_abs(runs.run("pd_digital_case1", kp=kp).error[:, 0]) for kp in (2.0, 50.0)}
    return "\n".join(
        [
            "## Why kp = 100 at T = 20 ms goes unstable while kp <= 50 helps",
            "",
            *MODEL_TEXT,
            "(`wmr_controller/study/sampled_stability.py`; "
            "`test/study/test_sampled_stability.py` checks them "
            "against the eigenvalues of A and of the exact ZOH discretization by the matrix "
            "exponential.) For kv = 1 and T = 20 ms: kp < 100 without delay, kp < "
            f"{g3(ss.kp_limit(1.0, 0.02, True))} with one sample of delay.",
            "",
            "**The paper's settings** (spectral radius of A, T = 20 ms):",
            "",
            table(["kp", "kv", "paper", "no delay", "one-sample delay"], settings),
            "",
            "**The boundary on the nonlinear simulator.** Runs of the real digital law on the "
            "real plant, from a 1 mm / 1 mrad error about a pose held at rest. The growth per "
            "sample is identified from the sampled velocity errors (a least-squares linear "
            "recurrence of the loop's order), and the gain where it crosses 1 is found by Brent's "
            "method. *Heading axis*: CG on the axle, where the projection decouples the heading. "
            "*Full robot*: the Bearcat file (CG 0.1 m ahead), errors in x and theta; its "
            "forward row and its yaw combination E = m d e_y + I' e_th are both such double "
            "integrators. The delay is a wrapper that applies each command one sample late "
            f"(`stability_sweeps.OneSampleDelay`). [plot]({link})",
            "",
            table(BOUNDARY_HEAD, boundary_rows),
            "",
            "**On the paper's trajectory** (digital Case I, c = 0.01, 10 s from rest, the full "
            "robot, kv = 1):",
            "",
            table(SWEEP_HEAD, _sweep_rows(runs)),
            "",
            "**Findings.** The boundaries found on the simulator are the closed forms: within "
            f"{100 * deviation[False]:.1f} % without delay and {100 * deviation[True]:.1f} % with "
            "it. The small excess is the wheel friction, which the law compensates only at t_k: "
            f"without friction the formula and the heading-axis runs give {still}. Without delay, "
            "both of the paper's failing digital settings sit exactly on the boundary: "
            "kp = 100 = 2 kv / T puts a complex pair on the unit circle, and kv = 100 = 2 / T a "
            "pole at z = -1. kp = 50 is well inside (rho = "
            f"{rho_text(ss.spectral_radius(50.0, 1.0, 0.02))}) and cuts the x transient of "
            f"Case I from {g3(sweep[2.0])} to {g3(sweep[50.0])}: the conclusions' "
            '"kp up to 50 helps". On '
            "Case IV the x error comes from the heading's trade with y (previous section) and kp "
            f"changes little (max abs e_x {g3(case4[2])}, {g3(case4[50])}, {g3(case4[100])} for "
            "kp = 2, 50, 100). kv = 100 leaves the dominant y error as it is (Case I table): its "
            "z = -1 mode is undamped but bounded. So the no-delay model matches the paper's "
            "report: 50 helps, kv = 100 brings nothing, and kp = 100 is at the edge: a little "
            "more gain (kp = 110, 150 grow) or any extra lag tips it over. Just past the edge "
            "the growth is slow "
            f"(rho = {rho_text(ss.spectral_radius(110.0, 1.0, 0.02))} per sample). The "
            "one-sample-delay model does not match. It would make kp = 50 unstable "
            f"(rho = {rho_text(ss.spectral_radius(50.0, 1.0, 0.02, True))}) and kv = 100 explosive "
            f"(rho = {rho_text(ss.spectral_radius(2.0, 100.0, 0.02, True))}), and the conclusions "
            "contradict both. Our simulator and the ROS lockstep have no delay. So kp = 100 does "
            "not blow up here within 10 s (neutral oscillation), where the paper's run did; that "
            "is a difference of a hair's breadth in phase lag (its integrator and its robot "
            "parameters are unknown), not of model.",
            "",
        ]
    )

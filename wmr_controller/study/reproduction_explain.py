"""The explanations of docs/reproduction.md, each measured with runs: why y does not follow
(``lateral_error``), and where our numbers differ from the paper's. The stability of the
sampled loop is in ``reproduction_stability``."""

from __future__ import annotations

from wmr_controller.model.dynamics import DiffDriveModel
from wmr_controller.study.lateral_error import (
    FeasibleSinusoid,
    demanded_drift,
    holonomic_error,
    lateral_gain,
    predicted_lateral_error,
)
from wmr_controller.study.reproduction_figures import lateral_figure
from wmr_controller.study.reproduction_format import g3, max_abs, table
from wmr_controller.study.reproduction_stability import stability_section  # noqa: F401 - re-export

OFFSETS = (0.0, 0.1, 0.3, 0.5)  # m, CG ahead of the axle (the Bearcat file says 0.1)
LATERAL_CASES = (  # (label, scenario stem, changes to it)
    ("PD kp = 4, kv = 10, c = 0.01", "pd_ct_same_kp4_kv10", {"c": 0.01}),
    ("PD per axis (best), c = 0.01", "pd_ct_axis_best", {}),
    ("PID Case II, quadratic", "pid_ct_case2_quadratic", {}),
    ("digital Case I, c = 0.01", "pd_digital_case1", {}),
    ("digital Case IV, quadratic", "pd_digital_case4", {}),
)
EQUAL_GAIN_SINUSOIDS = ("pd_ct_same_kp4_kv10", "pd_digital_case1")
QUADRATICS = ("pid_ct_case2_quadratic", "pd_digital_case4")
FEASIBLE = ("PD kp = 4, kv = 10, feasible sinusoid (r = 0)", "pd_ct_same_kp4_kv10")


def _holonomic_y(scenario, result) -> float:
    """max |e_y| of the same law on a fully actuated robot (e'' + kv e' + kp e + ki int e = 0)."""
    gains = scenario.law().gains
    e0 = result.q_d[0, 1] - result.q[0, 1]
    de0 = result.dq_d[0, 1] - result.dq[0, 1]
    period = (
        scenario.controller.get("sample_period")
        if scenario.controller["type"] == ("pd_digital")
        else None
    )
    t = result.t[:: round(period / result.integration_step)] if period else result.t
    return max_abs(holonomic_error(gains.kp[1], gains.kv[1], gains.ki[1], e0, de0, t, period))


def _lateral_row(runs, label, stem, changes, d, trajectory=None):
    run_changes = dict(changes, cg_offset=d)
    if trajectory is not None:
        run_changes["trajectory"] = trajectory
    result = runs.run(stem, **run_changes)
    scenario = runs.variant(stem, **{k: v for k, v in run_changes.items() if k != "trajectory"})
    model = DiffDriveModel(scenario.plant)
    traj = trajectory or scenario.trajectory()
    k = lateral_gain(model)
    pred = predicted_lateral_error(traj, model, result.t)
    drift = demanded_drift(traj, d, result.t)
    e = result.error
    cells = [
        label,
        g3(d),
        g3(k),
        g3(max_abs(drift)),
        g3(max_abs(pred)),
        g3(max_abs(e[:, 1])),
        g3(max_abs(e[:, 1] - pred)),
        g3(k * max_abs(pred)),
        g3(max_abs(e[:, 2])),
        g3(_holonomic_y(scenario, result)),
    ]
    return cells, (d, result.t, e[:, 1], pred, e[:, 2], -k * pred), max_abs(result.q[:, 2])


def lateral_section(runs, figures) -> str:
    header = [
        "case",
        "d [m]",
        "k = m d / I'",
        "max abs int r (demanded)",
        "model (*) max abs e_y",
        "run max abs e_y",
        "max abs (run - model)",
        "model k max abs e_y",
        "run max abs e_theta",
        "holonomic max abs e_y",
    ]
    rows, curves, worst, misfit, heading = [], [], {}, {}, {}
    for label, stem, changes in LATERAL_CASES:
        for d in OFFSETS:
            cells, curve, heading[stem, d] = _lateral_row(runs, label, stem, changes, d)
            rows.append(cells)
            if stem == "pd_digital_case4":
                curves.append(curve)
            if d == 0.0:
                worst[stem] = max_abs(curve[2] - curve[3])
            else:  # relative misfit of max |e_y|, run against model
                misfit[stem, d] = abs(max_abs(curve[2]) / max_abs(curve[3]) - 1.0)
    sinusoid_fit = max(v for (stem, _), v in misfit.items() if stem in EQUAL_GAIN_SINUSOIDS)
    quadratic_fit = max(v for (stem, _), v in misfit.items() if stem in QUADRATICS)
    sinusoid_th = max(v for (stem, _), v in heading.items() if stem in EQUAL_GAIN_SINUSOIDS)
    quadratic_th = max(v for (stem, _), v in heading.items() if stem in QUADRATICS)
    feasible = []
    for d in OFFSETS:
        traj = FeasibleSinusoid(0.01, d, runs.scenario(FEASIBLE[1]).duration)
        cells, curve, _ = _lateral_row(runs, FEASIBLE[0], FEASIBLE[1], {"c": 0.01}, d, traj)
        rows.append(cells)
        feasible.append(max_abs(curve[2]))
    link = figures.add(
        "lateral_error",
        lateral_figure,
        curves,
        "digital Case IV: e_y and e_theta, runs (solid) vs model (*) (dashed)",
    )
    bearcat = runs.scenario("pd_digital_case1")
    model = DiffDriveModel(bearcat.plant)
    k = lateral_gain(model)
    main = runs.run("pd_digital_case1").error
    ey_model = 2 * 0.01 / (1 + model.d * k)  # max |c (cos t - 1)| / (1 + d k), c = 0.01
    best, same = runs.run("pd_ct_axis_best").error, runs.run("pd_ct_same_kp4_kv10", c=0.01).error
    return "\n".join(
        [
            "## Why y is the axis that does not follow",
            "",
            "**Hypothesis.** The robot cannot move sideways: the axle midpoint has no lateral "
            "speed (A(q) dq = 0). The paper's references ignore that. Along q_d the axle would "
            "have to slide sideways at r(t) = -sin(th_d) dx_d + cos(th_d) dy_d - d dth_d "
            "(`Trajectory.feasibility_residual`, d = `cg_offset`). With the heading held near "
            "th_d ~ 0 (th_d = c sin t is small), the CG can move sideways only by turning "
            "about the axle (d dth) or by driving forward with a tilted heading (v th). Two wheel "
            "torques can enforce only the two error equations along the admissible motions, "
            "S(q)^T M (e'' + Kv e' + Kp e) = 0. At th ~ 0 their second row drives "
            "E = m d e_y + I' e_th to zero (I' = M[2,2]). With the same gains on y and theta "
            "the heading therefore gives up e_th = -k e_y, where k = m d / I', and linearized:",
            "",
            "    (1 + d k) de_y/dt = r(t) - v_d(t) k e_y,     e_th = -k e_y          (*)",
            "",
            "With the CG on the axle (d = 0) this is e_y(t) = integral of r, whatever the gains. "
            "A holonomic robot (lateral direction actuated) under the same law would have "
            "e'' + kv e' + kp e (+ ki int e) = 0 on y too. From rest on q_d(0) that is zero for "
            "the sinusoid, because dy_d(0) = 0.",
            "",
            "**Test with runs.** The same cases with the CG on the axle and further ahead "
            "(plant and controller both changed, `lateral_error.predicted_lateral_error` "
            f"integrating (*) along the reference; [plot]({link})). The last four rows use a "
            "feasible reference: the paper's x_d and th_d, and the y_d that the constraint "
            "allows (`FeasibleSinusoid`, r = 0).",
            "",
            table(header, rows),
            "",
            "**Findings.**",
            "",
            f"* d = 0: the run's e_y is the integral of the demanded lateral speed to "
            f"{g3(max(worst.values()))} m in every case, PD, PID or digital, whatever the gains. "
            'The heading error is then only the x/theta transient: theta is "zero" and the actual '
            "y stays at its start, exactly as the paper reports (Figs. 13-18).",
            "* d > 0: e_y shrinks by the factor 1 + m d^2 / I' and the heading gives up "
            f"e_th = -k e_y. For the Bearcat file (d = {g3(model.d)} m, k = {g3(k)}) "
            "digital Case I has "
            f"max abs e_y = {g3(max_abs(main[:, 1]))} (model {g3(ey_model)}) and "
            f"max abs e_th = {g3(max_abs(main[:, 2]))} (model {g3(k * ey_model)}). "
            f"Over d = 0.1 to 0.5, max abs e_y of run and model agree within "
            f"{100 * sinusoid_fit:.1f} % for the equal-gain sinusoids (abs th <= "
            f"{g3(sinusoid_th)} rad). For the quadratics, where abs th reaches {g3(quadratic_th)} "
            "rad and the forward motion adds the restoring "
            f"term v_d k e_y, they agree within {100 * quadratic_fit:.0f} %: a linear model at "
            "its limit, still with the right size and trend. With unequal gains on y and theta "
            "(per-axis case) E is no longer driven to zero alone, and the split between e_y and "
            "e_th departs from (*).",
            f"* A feasible reference removes the y error: max abs e_y = {g3(max(feasible))} m or "
            "less at every d, against about 0.02 m for the paper's sinusoid. The holonomic "
            "comparison gives 0 for the sinusoids. The y error is therefore the reference's "
            "infeasibility, not a gain or tuning problem: no choice of Kp, Kv, Ki changes the "
            "integral of r.",
            "* In the linear regime (c <= 0.1) this makes max abs e_y about "
            f"2c / (1 + m d^2 / I') = {g3(2 / (1 + model.d * k))} c for every equal-gain sinusoid "
            'case (the c-sweep above). The paper\'s per-axis set is "best" only because it ran at '
            "a smaller amplitude. At equal c = 0.01 its max abs e_y is "
            f"{g3(max_abs(best[:, 1]))} against {g3(max_abs(same[:, 1]))} for kp = 4, kv = 10, "
            f"and its e_th is larger ({g3(max_abs(best[:, 2]))} against "
            f"{g3(max_abs(same[:, 2]))}).",
            "",
        ]
    )


def differences_section(runs) -> str:
    sat = {
        stem: runs.run(stem).saturated.mean()
        for stem in ("pd_ct_same_kp10_kv1", "pd_ct_same_kp100_kv10", "pid_ct_kp10_kv10_ki10")
    }
    pd100, pid100 = runs.run("pd_ct_same_kp100_kv10").error, runs.run("pid_ct_kp100_kv10_ki0").error
    kp100 = runs.run("pd_digital_case4_kp100").error
    model = DiffDriveModel(runs.scenario("pd_digital_case1").plant)
    return "\n".join(
        [
            "## Where our numbers differ from the paper's, and why",
            "",
            "* **Robot parameters.** The Bearcat III's mass, inertia and CG position are not in "
            "the paper; ours are estimates. The CG offset decides how the heading and y errors "
            "share the one yaw torque (k = m d / I'). The paper's \"theta error zero\" next to a "
            'large y error, and its "actual y equals zero", are what our d = 0 runs show. With '
            f"our d = {g3(model.d)} m, theta carries k = {g3(lateral_gain(model))} rad per metre "
            "of y error instead.",
            "* **Unstated constants.** c, the run length and the start are our choices (tables "
            "above). The same-gain sets' metre-sized errors come from c ~ 1, where the heading "
            "swings by a radian and the wheels saturate. Wheel torque was at its limit "
            + ", ".join(f"{100 * v:.0f} % of the time in `{k}`" for k, v in sat.items())
            + ". The paper mentions no torque limit, so its large-c numbers cannot be matched "
            "closely. Pure feed-forward (kp = kv = 0) drifts with the run length and the start.",
            "* **The torque mapping.** Eq. 4 gives three generalized forces; the Bearcat has two "
            "motors. The paper does not say how it maps them. We project onto the admissible "
            "motions, tau_w = (S^T B)^-1 S^T tau3. That is the one mapping under which the "
            "robot obeys the two error equations S^T M (e'' + Kv e' + Kp e) = 0. Any mapping "
            "loses the lateral equation, but another one (a least-squares B^+, or using M^-1 "
            "with a fully actuated eq. 8) would weight e_y and e_th differently, or even track "
            "y if the simulated robot were not constrained.",
            "* **Identical laws, different reports.** PID with ki = 0 is PD: our "
            f"`pid_ct_kp100_kv10_ki0` and `pd_ct_same_kp100_kv10` agree (max abs e "
            f"{g3(max_abs(pid100))} and {g3(max_abs(pd100))}). The paper reports -17.00..2.50 "
            'for one and "no better" for the other, so something unstated changed between its '
            "two runs.",
            "* **kp = 100, digital.** Our simulator holds the command without delay. kp = 100 at "
            "kv = 1, T = 20 ms is then exactly marginal, and Case IV with kp = 100 stays bounded "
            f"for 10 s (max abs e = {g3(max_abs(kp100))}), where the paper saw instability. See "
            "the stability section: only a little extra lag is needed to cross the boundary.",
            "* **Details of ours the paper leaves open.** The PID integral uses the rectangle "
            "rule with conditional-integration anti-windup while a wheel saturates. The heading "
            "error is wrapped to (-pi, pi], so +-3.14 in the tables means the robot turned "
            "round. The CT laws are evaluated every 1 ms integration step and held over it.",
            "",
        ]
    )

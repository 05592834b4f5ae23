"""Regenerate the comparison table and figures of docs/controllers.md (about a minute).

    python -m wmr_controller.study.controller_figures      # prints the table, writes the PNGs

Every run: plant = config/bearcat_iii.yaml, law sampled at T = 20 ms (zero-order hold), RK4
step 1 ms, the figure-eight of the axle point (a = 2 m, peak speed 0.5 m/s, one lap 35.5 s),
metrics after t = 3 s. "rest": the robot at rest on q_d(0); "on ref": on q_d(0) with the
reference's velocity. "mismatch": the controller's model has mass and yaw inertia x 1.2.
"""

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from wmr_controller.common.paths import DOCS_DIR
from wmr_controller.laws.base import Gains  # noqa: E402
from wmr_controller.laws.nonholonomic import BacksteppingComputedTorque, PointComputedTorque  # noqa: E402
from wmr_controller.laws.paper import PdComputedTorque, PdDigitalComputedTorque, PidComputedTorque  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.integrator import RobotState  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.feasibility import project_samples  # noqa: E402
from wmr_controller.reference.flat import FigureEight  # noqa: E402
from wmr_controller.reference.paper import Sinusoid  # noqa: E402
from wmr_controller.sim.closed_loop import simulate  # noqa: E402

OUT = DOCS_DIR / "figures" / "controllers"
T, H, DURATION, T_FROM = 0.02, 0.001, 36.0, 3.0
ROBOT = robot_from_parameter_file()
PLANT = DiffDriveModel(ROBOT)
MODELS = {"exact": PLANT, "mismatch": DiffDriveModel(ROBOT.scaled(mass=1.2, inertia_z=1.2))}
EIGHT = FigureEight(size=2.0, peak_speed=0.5, cg_offset=ROBOT.cg_offset)

LAWS = {
    "pd_ct kp=kv=4": lambda m: PdComputedTorque(m, Gains.create(kp=4, kv=4), T),
    "pid_ct kp=kv=4 ki=1": lambda m: PidComputedTorque(m, Gains.create(kp=4, kv=4, ki=1), T),
    "pd_digital kp=kv=4": lambda m: PdDigitalComputedTorque(m, Gains.create(kp=4, kv=4), T),
    "pd_ct kp=2 kv=1 (paper)": lambda m: PdComputedTorque(m, Gains.create(kp=2, kv=1), T),
    "pid_ct kp=2 kv=1 ki=1 (paper)": lambda m: PidComputedTorque(
        m, Gains.create(kp=2, kv=1, ki=1), T
    ),
    "pd_digital kp=(2,0,2) kv=(1,10,1) (paper)": lambda m: PdDigitalComputedTorque(
        m, Gains.create(kp=(2, 0, 2), kv=(1, 10, 1)), T
    ),
    "point_ct L=0.2 kp=49 kv=14": lambda m: PointComputedTorque(
        m, Gains.create(kp=49, kv=14), lookahead=0.2, sample_period=T
    ),
    "backstepping_ct (defaults)": lambda m: BacksteppingComputedTorque(m, sample_period=T),
}
PLOTTED = ("pd_ct kp=kv=4", "pd_digital kp=kv=4", "point_ct L=0.2 kp=49 kv=14")
PLOTTED += ("backstepping_ct (defaults)",)


def start(kind, traj=EIGHT):
    q, dq, _ = traj.evaluate(0.0)
    v, w = PLANT.twist_from_velocity(q[2], dq) if kind == "on ref" else (0.0, 0.0)
    return RobotState(q[0], q[1], q[2], v, w)


def position_error(res):
    return np.hypot(res.error[:, 0], res.error[:, 1])


def table():
    rows, runs = [], {}
    for name, make in LAWS.items():
        cells = []
        for model_key, model in MODELS.items():
            for kind in ("rest", "on ref"):
                res = simulate(PLANT, make(model), EIGHT, DURATION, H, start(kind), T)
                keep = res.t >= T_FROM
                pos, head = position_error(res)[keep].max(), np.abs(res.error[keep, 2]).max()
                cells.append(f"{pos * 1e3:.4g} / {head * 1e3:.4g}")
                runs[name, model_key, kind] = res
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    print("| law | exact, rest | exact, on ref | mismatch, rest | mismatch, on ref |")
    print("|---|---|---|---|---|")
    print("\n".join(rows))
    return runs


def error_plot(runs, model_key):
    fig, ax = plt.subplots(figsize=(6.0, 3.2), dpi=80)
    for name in PLOTTED:
        res = runs[name, model_key, "rest"]
        ax.semilogy(res.t, np.maximum(position_error(res), 1e-7), label=name, lw=1)
    ax.axvline(T_FROM, color="0.6", ls=":", lw=1)
    ax.set(xlabel="t [s]", ylabel="|e_xy| [m]", ylim=(1e-7, 1.0))
    ax.set_title(f"figure-eight from rest, T = 20 ms, {model_key} model", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(OUT / f"figure_eight_error_{model_key}.png")
    plt.close(fig)


def offset_plot():
    fig, ax = plt.subplots(figsize=(4.6, 4.0), dpi=80)
    q0, _, _ = EIGHT.evaluate(0.0)
    off = RobotState(q0[0] - 0.3, q0[1] + 0.3, q0[2] + 0.3)
    ref = EIGHT.evaluate(np.linspace(0.0, 12.0, 600))[0]
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference (CG)")
    for name in ("pd_digital kp=kv=4", "point_ct L=0.2 kp=49 kv=14", "backstepping_ct (defaults)"):
        res = simulate(PLANT, LAWS[name](PLANT), EIGHT, 12.0, 0.002, off, T)
        ax.plot(res.q[:, 0], res.q[:, 1], lw=1, label=name)
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax.set_title("0.42 m, 0.3 rad off, at rest: first 12 s", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "offset_paths.png")
    plt.close(fig)


def sinusoid_plot():
    traj = Sinusoid(0.01)
    law = BacksteppingComputedTorque(PLANT, sample_period=T)
    res = simulate(PLANT, law, traj, 20.0, 0.002, RobotState(0.0, 0.01), T)
    k = np.arange(0, len(res.t), 10)
    qd, dqd, d2qd = traj.evaluate(res.t[k])
    pq, _, _ = project_samples(qd, dqd, d2qd, res.t[k], ROBOT.cg_offset)
    fig, ax = plt.subplots(figsize=(6.0, 3.0), dpi=80)
    ax.plot(res.t[k], qd[:, 2], "k--", lw=1, label="given theta_d (infeasible)")
    ax.plot(res.t[k], pq[:, 2], lw=2, alpha=0.5, label="nearest feasible theta")
    ax.plot(res.t[k], res.q[k, 2], lw=1, label="robot, backstepping_ct")
    ax.set(xlabel="t [s]", ylabel="theta [rad]")
    ax.set_title("paper sinusoid c = 0.01: heading", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "sinusoid_projection.png")
    plt.close(fig)
    print(
        "sinusoid: infeasible seen",
        law.infeasible_reference_seen,
        "max |e_xy| after 3 s",
        position_error(res)[res.t >= 3].max(),
    )


if __name__ == "__main__":
    runs = table()
    for key in MODELS:
        error_plot(runs, key)
    offset_plot()
    sinusoid_plot()

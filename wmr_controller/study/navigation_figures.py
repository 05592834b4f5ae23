"""Regenerate the table and figures of docs/navigation.md (a minute or two).

    python -m wmr_controller.study.navigation_figures   # rewrites the table, writes the PNGs

Each case of reference/plan_examples is driven offline by sim/plan_closed_loop.run_plan
(plant = config/bearcat_iii.yaml, RK4 step 2 ms, law sampled at T = 20 ms): what the nodes
drive in lockstep, to 1e-6 m (test/nodes/test_nav_lockstep.py). Plans once, or re-planned at
1 Hz from the robot's position along the case's route (RouteReplanner). Cross-track: the
robot's axle point from the polyline of the plan in force.
"""

from __future__ import annotations

import math
import re

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from wmr_controller.common.paths import DOCS_DIR  # noqa: E402
from wmr_controller.laws.registry import make_law  # noqa: E402
from wmr_controller.model.dynamics import DiffDriveModel  # noqa: E402
from wmr_controller.model.integrator import RobotState  # noqa: E402
from wmr_controller.model.robot_file import robot_from_parameter_file  # noqa: E402
from wmr_controller.reference.plan_examples import CASE_NAMES, example_case  # noqa: E402
from wmr_controller.reference.planned import PlanReference  # noqa: E402
from wmr_controller.sim.plan_closed_loop import goal_yaw_of, run_plan, start_pose  # noqa: E402

OUT = DOCS_DIR / "figures" / "navigation"
DOC = DOCS_DIR / "navigation.md"
MODEL = DiffDriveModel(robot_from_parameter_file())
LAWS = {
    "backstepping_ct": {"type": "backstepping_ct"},
    "pd_digital kp=kv=4": {"type": "pd_digital", "kp": 4.0, "kv": 4.0, "sample_period": 0.02},
}
MODES = ("once", "replan")
MARK = ("<!-- table:navigation -->", "<!-- /table:navigation -->")


def runs():
    """{(case, law, mode): PlanRun}, and the cases."""
    cases = {name: example_case(name) for name in CASE_NAMES}
    out = {}
    for name, (plan, factory, _) in cases.items():
        for law, spec in LAWS.items():
            for mode in MODES:
                out[name, law, mode] = run_plan(
                    MODEL,
                    make_law(spec, MODEL),
                    plan,
                    factory() if mode == "replan" else None,
                    mode,
                    goal_yaw=goal_yaw_of(plan),
                    max_time=400.0,
                )
    return out, cases


def reference_path(plan):
    """The axle path of the reference a plan becomes (from rest at its start), its
    duration, and the point of its drives where the curvature is largest (the cusp if
    there is one)."""
    ref = PlanReference(MODEL)
    out = ref.plan(plan, 0.0, RobotState(*start_pose(plan, MODEL.d)))
    t = np.linspace(0.0, out.trajectory.duration, 20001)
    sharpest, worst = None, -1.0
    for seg in out.trajectory.segments:
        if seg.kind == "drive":
            s = np.linspace(0.0, seg.path.length, 20001)
            p, _, kappa, _ = seg.path.evaluate(s)
            k = int(np.argmax(np.abs(kappa)))
            if abs(kappa[k]) > worst:
                sharpest, worst = p[k], abs(kappa[k])
    drives = [seg for seg in out.trajectory.segments if seg.kind == "drive"]
    if len(drives) > 1 and drives[0].reverse != drives[1].reverse:  # a cusp: look there
        sharpest = drives[0].end_pose()[0]
    return out.trajectory.motion(t).p, out.trajectory.duration, sharpest


def table(results, cases) -> str:
    lines = [
        "| case | poses | law | plans | reference s | time to goal s | cross-track max / RMS cm "
        "| torque step max N m | peak torque N m | at the limit |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, (plan, _, _) in cases.items():
        duration = reference_path(plan)[1]
        for law in LAWS:
            for mode in MODES:
                r = results[name, law, mode]
                counts = {}
                for _, status, _ in r.outcomes:
                    counts[status] = counts.get(status, 0) + 1
                plans = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
                step = np.abs(np.diff(r.tau, axis=0)).max()
                sat = np.mean(np.abs(r.tau).max(1) >= MODEL.max_wheel_torque - 1e-9)
                rms = math.sqrt(float(np.mean(r.cross_track**2)))
                lines.append(
                    f"| {name} | {len(plan)} | {law} | {mode}: {plans} | {duration:.1f} | "
                    f"{r.time_to_goal:.2f} | {100 * r.cross_track.max():.2f} / {100 * rms:.2f} | "
                    f"{step:.2f} | {np.abs(r.tau).max():.1f} | {100 * sat:.2f} % |"
                )
    return "\n".join(lines)


def _obstacles(ax, world):
    for x0, y0, x1, y1 in world.obstacles:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.8", zorder=0))
    ax.add_patch(Rectangle((0, 0), world.size, world.size, fill=False, color="0.5"))


def paths_figure(results, cases, law="backstepping_ct"):
    fig, axes = plt.subplots(2, 3, figsize=(15, 10))
    for ax, (name, (plan, _, world)) in zip(axes.ravel(), cases.items(), strict=True):
        _obstacles(ax, world)
        ax.plot(plan[:, 0], plan[:, 1], "k.:", ms=2, lw=0.8, label="plan")
        once, replan = results[name, law, "once"], results[name, law, "replan"]
        ax.plot(once.axle[:, 0], once.axle[:, 1], "C0-", lw=1.2, label="driven, plan sent once")
        ax.plot(
            replan.axle[:, 0], replan.axle[:, 1], "C1--", lw=1.0, label="driven, re-planned 1 Hz"
        )
        ax.plot(*plan[0, :2], "go")
        ax.plot(*plan[-1, :2], "r*", ms=10)
        lo, hi = plan[:, :2].min(0) - 0.8, plan[:, :2].max(0) + 0.8
        if not name.startswith("grid"):
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{name} ({len(plan)} poses)")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Plans and the axle path driven ({law}, through path_publisher's reference)")
    fig.tight_layout()
    fig.savefig(OUT / "paths.png", dpi=80)
    plt.close(fig)


def corners_figure(results, cases, law="backstepping_ct"):
    """Close-ups at the sharpest curve of each reference: grid corners, a zigzag vertex,
    the cusp."""
    views = [
        ("grid_5cm", "the sharpest corner of the 5 cm grid route"),
        ("grid_50cm", "the sharpest corner of the 50 cm grid route"),
        ("zigzag", "a sampling planner's polyline"),
        ("reverse_cusp", "forwards, cusp, in reverse"),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(18, 5))
    for ax, (name, title) in zip(axes, views, strict=True):
        plan, _, world = cases[name]
        ref, _, c = reference_path(plan)
        drive = results[name, law, "once"].axle
        _obstacles(ax, world)
        ax.plot(plan[:, 0], plan[:, 1], "k.:", ms=4, lw=0.8, label="plan")
        ax.plot(ref[:, 0], ref[:, 1], "C2-", lw=2.5, alpha=0.5, label="reference (smoothed)")
        ax.plot(drive[:, 0], drive[:, 1], "C0-", lw=1.0, label="driven")
        half = 0.3 if name != "reverse_cusp" else 1.2  # around the sharpest curve
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
    axes[0].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "corners.png", dpi=80)
    plt.close(fig)


def cross_track_figure(results, cases):
    fig, axes = plt.subplots(len(cases), 1, figsize=(12, 2.0 * len(cases)), sharex=False)
    for ax, name in zip(axes, cases, strict=True):
        for law, style in zip(LAWS, ("-", "--"), strict=True):
            for mode, color in zip(MODES, ("C0", "C1"), strict=True):
                r = results[name, law, mode]
                ax.plot(r.t, 100 * r.cross_track, color + style, lw=0.8, label=f"{law}, {mode}")
        ax.set_ylabel(f"{name}\ncm")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Cross-track from the plan in force (axle point)")
    fig.tight_layout()
    fig.savefig(OUT / "cross_track.png", dpi=80)
    plt.close(fig)


def write_table(text: str) -> None:
    doc = DOC.read_text()
    pattern = re.compile(re.escape(MARK[0]) + ".*?" + re.escape(MARK[1]), re.S)
    if not pattern.search(doc):
        raise SystemExit(f"{DOC}: no {MARK[0]} ... {MARK[1]} markers")
    DOC.write_text(pattern.sub(lambda _m: f"{MARK[0]}\n{text}\n{MARK[1]}", doc))


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    results, cases = runs()
    text = table(results, cases)
    print(text)
    write_table(text)
    paths_figure(results, cases)
    corners_figure(results, cases)
    cross_track_figure(results, cases)
    print(f"wrote {OUT}/paths.png, corners.png, cross_track.png and the table of {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Regenerate the latency figure of docs/controllers.md (about a minute).

    python -m wmr_controller.study.latency_figures      # prints the points, writes the PNG

The seeded virtual-time loop (wmr_sim/virtual_loop.py) on the link rig of
test/system/test_faults_links.py: the same delay on both links, DDS 0.5 ms per hop, compute
0.5 ms, ticks up to 1 ms late, input_timeout and command_timeout 0.2 s; 5 seeds per point
(the controller's phase drawn in [0, T)), the true position error RMS after settling, min and
max over the seeds. Left: pd_digital (kp 9, kv 6) on the circle (1 m, 0.3 m/s). Middle:
backstepping_ct on the figure-eight (2 m, 0.5 m/s). Both without the prediction, with it
(actuation latency = the loop's), and with the controller's mass and yaw inertia 20 % off.
Right: backstepping_ct at 100 ms, the actuation latency set wrong.
"""

from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from wmr_controller.common.paths import CONFIG_DIR, DOCS_DIR  # noqa: E402
from wmr_controller.sim.scenario import load_scenario, parse_scenario  # noqa: E402
from wmr_controller.study import latency_rig as rig  # noqa: E402
from wmr_controller.study.latency_rig import CIRCLE, COMPUTE, MISMATCH, TRANSPORT  # noqa: E402

OUT = DOCS_DIR / "figures" / "controllers"
SEEDS = range(5)
DELAYS = (0.0, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.125, 0.15)


def scenarios():
    eight = CONFIG_DIR / "controllers" / "figure_eight_backstepping_ct.yaml"
    eight_off = CONFIG_DIR / "controllers" / "figure_eight_backstepping_ct_mismatch.yaml"
    circle_off = {**CIRCLE, "controller": {**CIRCLE["controller"], **MISMATCH}}
    return {
        "pd_digital, circle 0.3 m/s": (
            parse_scenario(CIRCLE),
            parse_scenario(circle_off),
            6.0,
            3.0,
        ),
        "backstepping_ct, figure-eight 0.5 m/s": (
            load_scenario(eight),
            load_scenario(eight_off),
            12.0,
            5.0,
        ),
    }


def rms_spread(scenario, duration, start, delay, predict, latency=None):
    """(min, max) over the seeds of the true position error RMS [m]."""
    values = []
    for seed in SEEDS:
        r = rig.run(scenario, duration, {"delay": delay}, seed, predict, latency)
        values.append(r.position_rms(start))
    return min(values), max(values)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ms = 1e3 * np.array(DELAYS)
    for ax, (title, (exact, off, duration, start)) in zip(axes, scenarios().items(), strict=False):
        curves = {
            "without prediction": (exact, False),
            "with prediction": (exact, True),
            "with prediction, model mass/inertia +20 %": (off, True),
        }
        for label, (scenario, predict) in curves.items():
            lo, hi = np.array([rms_spread(scenario, duration, start, d, predict) for d in DELAYS]).T
            print(
                title, label, [f"{1e3 * a:.3g}-{1e3 * b:.3g}" for a, b in zip(lo, hi, strict=True)]
            )
            ax.fill_between(ms, 1e3 * lo, 1e3 * hi, alpha=0.3)
            ax.plot(ms, 1e3 * hi, marker="o", label=label)
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 1e4)
        ax.set_xlabel("delay of each link [ms]")
        ax.set_ylabel("true position error RMS [mm]")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    exact, _, duration, start = scenarios()["backstepping_ct, figure-eight 0.5 m/s"]
    true = 0.1 + 2 * TRANSPORT + COMPUTE
    factors = np.array([0.0, 0.25, 0.5, 0.75, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0])
    lo, hi = np.array([rms_spread(exact, duration, start, 0.1, True, f * true) for f in factors]).T
    print("actuation latency / true", list(factors), [f"{1e3 * b:.3g}" for b in hi])
    ax = axes[2]
    ax.fill_between(factors, 1e3 * lo, 1e3 * hi, alpha=0.3)
    ax.plot(factors, 1e3 * hi, marker="o", label="backstepping_ct, 100 ms each way")
    ax.set_yscale("log")
    ax.set_xlabel("prediction.actuation_latency / the loop's actuation latency")
    ax.set_ylabel("true position error RMS [mm]")
    ax.set_title("the actuation latency set wrong")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "latency_error_vs_delay.png", dpi=90)
    print(f"wrote {OUT / 'latency_error_vs_delay.png'}")


if __name__ == "__main__":
    main()

"""Paper-style figures: tracking errors vs time, desired vs actual x, y, theta, and the xy path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

AXIS_LABELS = ("x [m]", "y [m]", "theta [rad]")


def _pyplot():
    import matplotlib  # noqa: PLC0415 - only tools that plot pay for matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def write_plots(t, q, q_d, error, output: Path, title: str = "") -> list[Path]:
    """Three PNGs in ``output``; returns their paths."""
    plt = _pyplot()
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    q, q_d = np.array(q, dtype=float), np.array(q_d, dtype=float)
    q[:, 2], q_d[:, 2] = np.unwrap(q[:, 2]), np.unwrap(q_d[:, 2])
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(("e_x [m]", "e_y [m]", "e_theta [rad]")):
        ax.plot(t, error[:, i], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error")
    ax.set_title(f"Tracking errors {title}".strip())
    ax.grid(True, alpha=0.3)
    ax.legend()
    paths.append(_save(fig, output / "tracking_errors.png", plt))

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, q_d[:, i], "--", label="desired")
        ax.plot(t, q[:, i], label="actual")
        ax.set_ylabel(AXIS_LABELS[i])
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    axes[0].set_title(f"Desired vs actual {title}".strip())
    axes[-1].set_xlabel("t [s]")
    paths.append(_save(fig, output / "desired_vs_actual.png", plt))

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(q_d[:, 0], q_d[:, 1], "--", label="desired")
    ax.plot(q[:, 0], q[:, 1], label="actual")
    ax.plot(q[0, 0], q[0, 1], "o", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"Path of the CG {title}".strip())
    paths.append(_save(fig, output / "xy_path.png", plt))
    return paths


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

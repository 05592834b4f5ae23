"""Paper-style figures: tracking errors vs time, desired vs actual x, y, theta, and the xy path.

Legible at their default size: tick labels never overlap (``thin_ticks``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

AXIS_LABELS = ("x [m]", "y [m]", "theta [rad]")


def _pyplot():
    import matplotlib  # noqa: PLC0415 - only tools that plot pay for matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def make_figures(t, q, q_d, error, title: str = "") -> list:
    """[(file name, figure)] of the three plots (thinned ticks; close them after use)."""
    plt = _pyplot()
    q, q_d = np.array(q, dtype=float), np.array(q_d, dtype=float)
    q[:, 2], q_d[:, 2] = np.unwrap(q[:, 2]), np.unwrap(q_d[:, 2])
    figures = []

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(("e_x [m]", "e_y [m]", "e_theta [rad]")):
        ax.plot(t, error[:, i], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error e = q_d - q")
    ax.set_title(f"Tracking errors {title}".strip())
    ax.grid(True, alpha=0.3)
    ax.legend()
    figures.append(("tracking_errors.png", fig))

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, q_d[:, i], "--", label="desired")
        ax.plot(t, q[:, i], label="actual")
        ax.set_ylabel(AXIS_LABELS[i])
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    axes[0].set_title(f"Desired vs actual {title}".strip())
    axes[-1].set_xlabel("t [s]")
    figures.append(("desired_vs_actual.png", fig))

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
    figures.append(("xy_path.png", fig))
    for _, fig in figures:
        fig.tight_layout()
        thin_ticks(fig)
    return figures


def write_plots(t, q, q_d, error, output: Path, title: str = "") -> list[Path]:
    """Three PNGs in ``output``; returns their paths."""
    plt = _pyplot()
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in make_figures(t, q, q_d, error, title):
        fig.savefig(output / name, dpi=110)
        plt.close(fig)
        paths.append(output / name)
    return paths


def overlapping_ticks(fig) -> list[str]:
    """'<axis label>: a / b' for each pair of neighbouring tick labels that touch, as drawn."""
    fig.canvas.draw()
    return _overlaps(fig)


def thin_ticks(fig, max_rounds: int = 8) -> None:
    """Fewer ticks on each axis whose tick labels overlap, until none do. Laid out, not drawn:
    the labels' extents come from the text layout of the current ticks (a draw per axis and
    round cost most of a report)."""
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    bins = {}
    for _ in range(max_rounds):
        crowded = [a for a in _axes(fig) if _touching(fig, a) and bins.get(a, 9) > 2]
        if not crowded:
            return
        for axis in crowded:
            bins[axis] = bins.get(axis, 9) - (2 if bins.get(axis, 9) > 5 else 1)
            axis.set_major_locator(MaxNLocator(nbins=bins[axis], steps=[1, 2, 2.5, 5, 10]))


def _axes(fig):
    return [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)]


def _overlaps(fig) -> list[str]:
    return [
        f"{axis.get_label_text() or axis.axes.get_title()}: {a} / {b}"
        for axis in _axes(fig)
        for a, b in _touching(fig, axis)
    ]


def _touching(fig, axis) -> list[tuple[str, str]]:
    """Neighbouring tick labels of ``axis`` whose boxes (with 5 % air) overlap."""
    renderer = fig.canvas.get_renderer()
    horizontal = axis.axis_name == "x"
    labels = [lb for lb in axis.get_ticklabels() if lb.get_visible() and lb.get_text()]
    boxes = [(lb.get_window_extent(renderer), lb.get_text()) for lb in labels]
    boxes.sort(key=lambda b: b[0].x0 if horizontal else b[0].y0)
    air = (1.05, 1.0) if horizontal else (1.0, 1.05)
    return [
        (ta, tb) for (a, ta), (b, tb) in zip(boxes, boxes[1:], strict=False)
        if a.expanded(*air).overlaps(b)
    ]  # fmt: skip

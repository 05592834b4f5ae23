"""Paper-style figures: tracking errors vs time, desired vs actual x, y, theta, and the xy path.

Legible at their default size: tick labels never overlap (``thin_ticks``).
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import numpy as np

AXIS_LABELS = ("x [m]", "y [m]", "theta [rad]")


def _pyplot():
    import matplotlib  # noqa: PLC0415 - only tools that plot pay for matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _errors(plt, t, q, q_d, error, title):
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(("e_x [m]", "e_y [m]", "e_theta [rad]")):
        ax.plot(t, error[:, i], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error e = q_d - q")
    ax.set_title(f"Tracking errors {title}".strip())
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def _desired_vs_actual(plt, t, q, q_d, error, title):
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, q_d[:, i], "--", label="desired")
        ax.plot(t, q[:, i], label="actual")
        ax.set_ylabel(AXIS_LABELS[i])
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    axes[0].set_title(f"Desired vs actual {title}".strip())
    axes[-1].set_xlabel("t [s]")
    return fig


def _xy_path(plt, t, q, q_d, error, title):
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
    return fig


FIGURES = {
    "tracking_errors.png": _errors,
    "desired_vs_actual.png": _desired_vs_actual,
    "xy_path.png": _xy_path,
}


def make_figures(t, q, q_d, error, title: str = "", names=tuple(FIGURES)) -> list:
    """[(file name, figure)] of the plots ``names`` (thinned ticks; close them after use)."""
    plt = _pyplot()
    q, q_d = np.array(q, dtype=float), np.array(q_d, dtype=float)
    q[:, 2], q_d[:, 2] = np.unwrap(q[:, 2]), np.unwrap(q_d[:, 2])
    figures = [(name, FIGURES[name](plt, t, q, q_d, error, title)) for name in names]
    for _, fig in figures:
        fig.tight_layout()
        thin_ticks(fig)
    return figures


def _write(names, t, q, q_d, error, output: Path, title: str) -> None:
    plt = _pyplot()
    for name, fig in make_figures(t, q, q_d, error, title, names):
        fig.savefig(output / name, dpi=110)
        plt.close(fig)


def write_plots(t, q, q_d, error, output: Path, title: str = "", processes: int = 1) -> list:
    """The PNGs of FIGURES in ``output``; returns their paths. ``processes`` > 1 shares them
    out to forked copies of this process, only where no other thread can hold a lock the copy
    would inherit held (no Python thread, no rclpy and its DDS threads); what a copy failed to
    write is written here after."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    names = list(FIGURES)
    n = max(1, min(processes, len(names)))
    shares = [names[k::n] for k in range(n)]  # none empty
    children = {}
    alone = threading.active_count() == 1 and "rclpy" not in sys.modules
    if n > 1 and hasattr(os, "fork") and alone:
        for share in shares[1:]:
            pid = os.fork()
            if pid == 0:  # the copy: its share, then out without the parent's exit handlers
                code = 1
                try:
                    _write(share, t, q, q_d, error, output, title)
                    code = 0
                finally:
                    os._exit(code)
            children[pid] = share
        mine = shares[0]
    else:
        mine = names
    _write(mine, t, q, q_d, error, output, title)
    for pid, share in children.items():
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            _write(share, t, q, q_d, error, output, title)
    return [output / name for name in names]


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

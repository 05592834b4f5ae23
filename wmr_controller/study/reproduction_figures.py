"""Figures of docs/reproduction.md: one per experiment (the paper's three plots in one) and one
per explanation. ``Figures`` writes PNGs (small: 100 dpi) or, without a folder, only names them
so the document's text is the same whether or not the figures are drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np

LINK_PREFIX = "figures/reproduction"
DPI = 100


class Figures:
    """``add(name, draw, *args)`` -> the Markdown link target; draws only with a folder."""

    def __init__(self, folder: Path | None):
        self.folder = Path(folder) if folder is not None else None
        self.written: list[Path] = []

    @property
    def drawing(self) -> bool:
        return self.folder is not None

    def add(self, name: str, draw, *args) -> str:
        if self.folder is not None:
            from wmr_controller.tools.plots import _pyplot  # noqa: PLC0415 - matplotlib only here

            plt = _pyplot()
            self.folder.mkdir(parents=True, exist_ok=True)
            fig = draw(plt, *args)
            path = self.folder / f"{name}.png"
            fig.savefig(path, dpi=DPI, metadata={"Software": None})
            plt.close(fig)
            self.written.append(path)
        return f"{LINK_PREFIX}/{name}.png"


def experiment_figure(plt, result, title: str):
    """Tracking errors, desired vs actual x, y, theta, and the xy path of one run."""
    fig = plt.figure(figsize=(10, 5.6))
    grid = fig.add_gridspec(3, 2, width_ratios=(1.25, 1.0))
    t, q, q_d, e = result.t, result.q.copy(), result.q_d.copy(), result.error
    q[:, 2], q_d[:, 2] = np.unwrap(q[:, 2]), np.unwrap(q_d[:, 2])
    labels = ("x [m]", "y [m]", "theta [rad]")
    for i in range(3):
        ax = fig.add_subplot(grid[i, 0])
        ax.plot(t, q_d[:, i], "--", label="desired")
        ax.plot(t, q[:, i], label="actual")
        ax.set_ylabel(labels[i])
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.set_title("desired vs actual")
            ax.legend(fontsize=8)
        if i == 2:
            ax.set_xlabel("t [s]")
    ax = fig.add_subplot(grid[0:2, 1])
    for i, name in enumerate(("e_x [m]", "e_y [m]", "e_theta [rad]")):
        ax.plot(t, e[:, i], label=name)
    ax.set_title("tracking errors e = q_d - q")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax = fig.add_subplot(grid[2, 1])
    ax.plot(q_d[:, 0], q_d[:, 1], "--", label="desired")
    ax.plot(q[:, 0], q[:, 1], label="actual")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def c_sweep_figure(plt, cs, ratios):
    """max|e_y| / c against c, one line per case (``ratios``: {label: [ratio per c]})."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, values in ratios.items():
        ax.semilogx(cs, values, "o-", label=label)
    ax.set_xlabel("c [m, rad]")
    ax.set_ylabel("max |e_y| / c")
    ax.set_title("Sinusoid: lateral error per unit amplitude")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def lateral_figure(plt, curves, title: str):
    """e_y and e_theta against t, simulated vs the lateral model, one colour per cg_offset."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for n, (d, t, sim, pred, sim_th, pred_th) in enumerate(curves):
        color = f"C{n}"
        axes[0].plot(t, sim, color=color, label=f"d = {d:g} m, run")
        axes[0].plot(t, pred, "--", color=color, label=f"d = {d:g} m, model (*)")
        axes[1].plot(t, sim_th, color=color)
        axes[1].plot(t, pred_th, "--", color=color)
    axes[0].set_ylabel("e_y [m]")
    axes[1].set_ylabel("e_theta [rad]")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def stability_figure(plt, kps, formula, simulated, period, kv):
    """Spectral radius against kp: closed forms (lines) and identified from runs (points)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for n, (label, values) in enumerate(formula.items()):
        ax.plot(kps, values, color=f"C{n}", label=f"{label}: eigenvalues of A")
        ax.plot(kps, simulated[label], "o", color=f"C{n}", ms=4, label=f"{label}: simulator")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("kp [1/s^2]")
    ax.set_ylabel("spectral radius per sample")
    ax.set_title(f"Sampled PD loop, T = {period * 1e3:g} ms, kv = {kv:g}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig

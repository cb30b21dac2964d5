"""Summaries of a study as figures: a tornado chart and a scatter matrix.

Tornado, one panel per scalar output y, one bar per varied key x_j, over the
variants whose status is ok:

* grid (the key takes a few levels): the range of the main effect, the mean of
  y over the variants at each level of x_j, minus the mean of y;
* a sample (lhs, monte-carlo, a table of many values): ±1σ of x_j through the
  least-squares plane y ≈ b₀ + Σ b_j x_j, the bar from −b_j σ_j to +b_j σ_j
  (σ_j the sample standard deviation of x_j).

Scatter matrix: y against x_j for every output and key. Axis labels carry the
units read from the names' suffixes (``_m``, ``_N``, ``_Pa``, ``_N_per_m``, ...).
"""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import ticker  # noqa: E402

from .table import StudyTable  # noqa: E402

#: Name suffix -> unit, longest first.
UNITS = (("_N_per_m", "N/m"), ("_m_per_N", "m/N"), ("_Nm2", "N·m²"), ("_m2", "m²"),
         ("_Pa", "Pa"), ("_J", "J"), ("_N", "N"), ("_m", "m"), ("_s", "s"))
#: At most this many levels make a key a grid axis (else a sampled one).
GRID_LEVELS = 12


def unit(name: str) -> str:
    """The unit of a column or key name (``du_warp_m@20N`` -> m); 1 if dimensionless."""
    base = re.sub(r"@[^@]*N$", "", name)
    for suffix, u in UNITS:
        if base.endswith(suffix):
            return u
    return "1"


def label(name: str) -> str:
    return f"{name} [{unit(name)}]"


def _ticks(axis) -> None:
    """Plain tick labels (no offset text to collide with the axis label), few of them."""
    axis.set_major_locator(ticker.MaxNLocator(4))
    axis.set_major_formatter(ticker.FormatStrFormatter("%.3g"))


def _ok(table: StudyTable) -> np.ndarray:
    return table.column("status") == "ok"


def effects(table: StudyTable, keys: list[str], output: str) -> dict[str, tuple[float, float]]:
    """(low, high) change of ``output`` per key (module docstring), over the ok rows."""
    ok = _ok(table)
    y = table.column(output)[ok]
    finite = np.isfinite(y)
    xs = {k: table.column(k)[ok][finite] for k in keys}
    y = y[finite]
    out = {}
    if y.size == 0:
        return {k: (0.0, 0.0) for k in keys}
    sampled = [k for k in keys if len(np.unique(xs[k])) > GRID_LEVELS]
    if sampled:
        # standardised columns (x − mean)/σ: keys of 1e-7 and 1e9 alike, and the
        # coefficient of a column is b_j σ_j itself
        sigma = [np.std(xs[k], ddof=1) for k in sampled]
        design = np.column_stack([np.ones(y.size)] + [(xs[k] - np.mean(xs[k])) / s
                                                      for k, s in zip(sampled, sigma)])
        coef = np.linalg.lstsq(design, y, rcond=None)[0][1:]
        for k, half in zip(sampled, coef):
            out[k] = (-float(half), float(half))
    for k in keys:
        if k in sampled:
            continue
        means = [float(np.mean(y[xs[k] == level])) for level in np.unique(xs[k])]
        out[k] = (min(means) - float(np.mean(y)), max(means) - float(np.mean(y)))
    return out


def plot_tornado(table: StudyTable, keys: list[str], outputs: list[str]):
    """One tornado panel per output (module docstring). Returns the Figure."""
    n = max(1, len(outputs))
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 0.5 * len(keys) * rows + 2.2 * rows),
                             constrained_layout=True, squeeze=False)
    for ax, output in zip(axes.ravel(), outputs):
        eff = effects(table, keys, output)
        order = sorted(keys, key=lambda k: abs(eff[k][1] - eff[k][0]))  # largest on top
        pos = np.arange(len(order))
        low = np.array([eff[k][0] for k in order])
        high = np.array([eff[k][1] for k in order])
        ax.barh(pos, low, color="C1", label="low side (−1σ / lowest level mean)")
        ax.barh(pos, high, color="C0", label="high side (+1σ / highest level mean)")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_yticks(pos, order, fontsize=8)
        ax.set_xlabel(f"change in {label(output)}")
        _ticks(ax.xaxis)
        ax.set_title(output, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    for ax in axes.ravel()[len(outputs):]:
        ax.set_visible(False)
    handles, names = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=7, loc="outside lower center", ncols=2)
    fig.suptitle("Effect of each varied key (grid: range of the level means; "
                 "sample: ±1σ through the least-squares plane)", fontsize=9)
    return fig


def plot_scatter_matrix(table: StudyTable, keys: list[str], outputs: list[str]):
    """Every output against every varied key over the ok variants. Returns the Figure."""
    ok = _ok(table)
    fig, axes = plt.subplots(len(outputs), len(keys), squeeze=False, constrained_layout=True,
                             figsize=(2.8 * len(keys) + 1, 2.3 * len(outputs) + 0.5))
    for i, output in enumerate(outputs):
        y = table.column(output)[ok]
        for j, key in enumerate(keys):
            ax = axes[i, j]
            ax.plot(table.column(key)[ok], y, ".", ms=4, alpha=0.7)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            _ticks(ax.xaxis)
            _ticks(ax.yaxis)
            if i == len(outputs) - 1:
                ax.set_xlabel(label(key), fontsize=8)
            if j == 0:
                ax.set_ylabel(label(output), fontsize=8)
    fig.suptitle(f"{int(ok.sum())} variants with status ok", fontsize=9)
    return fig

"""export.png: the biaxial map as stress–strain curves at fixed transverse strains, with
the exported law drawn over it (figures from results only; never plt.show())."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .biaxial import BiaxialMap  # noqa: E402
from .law158 import Law158  # noqa: E402


def plot_export(fabric: BiaxialMap, law: Law158 | None = None, title: str = ""):
    """Two panels (warp, weft): the map's points (markers) at each grid transverse strain
    and on the uniaxial edge; over them the exported law: LAW158 solved on a fine strain
    grid (``law``), else the LS-DYNA table curves and FORM = 14 curves as the deck holds
    them (straight between the points). Returns the Figure."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    mpa, pct = 1e-6, 100.0
    for ax, fam, other in ((axes[0], "warp", "weft"), (axes[1], "weft", "warp")):
        grid = fabric.grid(f"stress_{fam}_Pa")
        lines = grid.T if fam == "warp" else grid
        fine = np.linspace(0.0, fabric.strain_max, 60)
        for k, (value, line) in enumerate(zip(fabric.strains, lines)):
            colour = f"C{k % 10}"
            ax.plot(pct * fabric.strains, mpa * line, "o", color=colour, ms=5,
                    label=f"map, {other} strain {pct * value:.3g} %")
            if law is not None:
                own, trans = (fine, np.full_like(fine, value))
                sc, st, _ = law.solve(*(own, trans) if fam == "warp" else (trans, own))
                ax.plot(pct * fine, mpa * (sc if fam == "warp" else st), "-", color=colour)
            else:
                ax.plot(pct * fabric.strains, mpa * line, "-", color=colour)
        edge = fabric.edge(fam)
        if edge:
            e_own = np.array([0.0] + [r[f"strain_{fam}"] for r in edge])
            e_trans = np.array([0.0] + [r[f"strain_{other}"] for r in edge])
            s_own = np.array([0.0] + [r[f"stress_{fam}_Pa"] for r in edge])
            ax.plot(pct * e_own, mpa * s_own, "ks", ms=5, label=f"map, uniaxial {fam}")
            if law is not None:
                path = np.interp(fine, e_own, e_trans)
                sc, st, _ = law.solve(*(fine, path) if fam == "warp" else (path, fine))
                ax.plot(pct * fine, mpa * (sc if fam == "warp" else st), "k--")
            else:
                ax.plot(pct * e_own, mpa * s_own, "k--")
        ax.set_xlabel(f"{fam} strain [%]")
        ax.set_ylabel(f"{fam} stress [MPa] (thickness {fabric.thickness_m:g} m)")
        ax.set_title(f"{fam}: markers the map, lines the exported law")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig

"""shear.png of a shear sweep, and the tension rows its sweep.png is drawn from."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from woven_nlp.present.plotting import plt
from woven_nlp.loading.shear_sweep import tension_part


def plot_shear(result, pretensions=None):
    """Two panels against γ: the normalised shear force F_sh = C_s/cos γ with its friction
    and lateral parts, the locking angle marked; the shear path's works (W_shear, its
    friction part W_dis) and the change of stored energy. With ``pretensions``
    (shear_pretension.Pretensions) two more below: one curve of F_sh per tension and the
    coupling C_s(P)/C_s(0). Returns the Figure."""
    r = result
    gamma = r["shear_angle_deg"]
    moving = (gamma != 0.0) | (r["shear_torque_area_N_per_m"] != 0.0)
    start = int(np.argmax(moving)) - 1 if moving.any() else len(gamma) - 1
    sel = slice(max(start, 0), None)
    g = gamma[sel]
    cos = np.cos(np.radians(g))
    if pretensions is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    else:
        fig, grid = plt.subplots(2, 2, figsize=(11, 8.8), constrained_layout=True)
        axes = grid[0]
        draw_pretensions(grid[1], pretensions)
    ax = axes[0]
    ax.plot(g, r["shear_force_N_per_m"][sel], "k-o", ms=3, lw=2, label="F_sh = C_s/cos γ")
    ax.plot(g, r["shear_torque_friction_N_per_m"][sel] / cos, "C0--",
            label="crossover friction")
    lateral = (r["shear_torque_lateral_N_per_m"][sel]
               + r["shear_torque_lateral_friction_N_per_m"][sel]) / cos
    ax.plot(g, lateral, "C1:", label="lateral contact (elastic + friction)")
    lock = r["lock_angle_deg"][-1]
    ax.axvline(lock, color="C3", lw=1)
    ax.axvline(-lock, color="C3", lw=1)
    ax.text(lock, 0.0, f" γ_lock = {lock:.3g}°", color="C3", fontsize=8, rotation=90,
            va="bottom")
    ax.set_xlim(min(np.min(g), 0.0, -lock if np.min(g) < 0 else 0.0) - 1.0,
                max(np.max(g), 0.0, lock if np.max(g) > 0 else 0.0) + 2.0)
    ax.set_xlabel("shear angle γ [°]")
    ax.set_ylabel("normalised shear force [N/m]")
    ax.set_title(f"Shear at P_wa = {r['load_warp_N'][-1]:.4g} N, "
                 f"μ = {r.scene.contact.friction_coefficient:g}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    u = r.total_energy_J[sel] + r["energy_lateral_J"][sel]
    ax.plot(g, r["work_shear_J"][sel], "k-", lw=2, label="W_shear = ∫M_γ dγ")
    ax.plot(g, r["work_friction_J"][sel], "C0--", label="W_dis (friction)")
    ax.plot(g, u - u[0], "C2-.", label="ΔU (stored)")
    inflow = r["work_external_J"][sel] + r["work_patch_J"][sel]
    ax.plot(g, inflow - inflow[0], "C4:", lw=2, label="ΔW_ext + ΔW_patch")
    ax.set_xlabel("shear angle γ [°]")
    ax.set_ylabel("energy, whole scene [J]")
    ax.set_title("Works of the shear path")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    title = f"{r.scene.name}  (NR = {r.scene.contact.points})"
    if not r.complete:
        title += f"  — STOPPED: {r.stopped}"
    fig.suptitle("\n".join(textwrap.wrap(title, 140)), fontsize=8)
    return fig


def draw_pretensions(axes, pre) -> None:
    """Two panels: F_sh against γ, one curve per tension with its locking angle marked (a
    dotted line of its colour), and the coupling C_s(P)/C_s(0) against γ."""
    ax, ax_ratio = axes
    for k, p in enumerate(pre.tensions_N):
        rows = pre.shear_rows(k)
        if not rows:
            continue
        start = tension_part(pre.results[k]).rows[-1]
        g = [start["shear_angle_deg"]] + [r["shear_angle_deg"] for r in rows]
        f = [0.0] + [r["shear_force_N_per_m"] for r in rows]
        colour = f"C{k % 10}"
        ax.plot(g, f, "-o", color=colour, ms=3, label=f"P = {p:g} N")
        ax.axvline(math.copysign(rows[-1]["lock_angle_deg"], g[-1]), color=colour, ls=":",
                   lw=1)
        ratio = pre.coupling_ratio(k)
        ax_ratio.plot([r["shear_angle_deg"] for r in rows], ratio, "-o", color=colour, ms=3,
                      label=f"P = {p:g} N: {ratio[-1]:.3g} at {rows[-1]['shear_angle_deg']:.3g}°")
    ax.set_xlabel("shear angle γ [°]")
    ax.set_ylabel("normalised shear force [N/m]")
    ax.set_title("One curve per warp tension P (dotted: its locking angle)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax_ratio.set_xlabel("shear angle γ [°]")
    ax_ratio.set_ylabel("C_s(P)/C_s(0)")
    ax_ratio.set_title("Tension–shear coupling")
    ax_ratio.grid(alpha=0.3)
    ax_ratio.legend(fontsize=8)

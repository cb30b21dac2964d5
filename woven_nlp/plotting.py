"""Figures from results only (the library never calls plt.show())."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_sweep(result):
    """Three panels: tensile curve and its flexural/extensional split; reaction force and
    contact area against load; the energy ledger. Returns the Figure."""
    r = result
    p = r["load_warp_N"]
    mm = 1e3
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    ax = axes[0]
    ax.plot(mm * r["du_warp_m"], p, "k-", lw=2, label="warp total Δu")
    ax.plot(mm * r["du_warp_flex_m"], p, "C0--", label="warp flexural Δu_f")
    ax.plot(mm * r["du_warp_ext_m"], p, "C1-.", label="warp extensional Δu_ex")
    if np.any(r["load_weft_N"] != 0) or np.any(np.abs(r["du_weft_m"]) > 0):
        ax.plot(mm * r["du_weft_m"], p, "C2:", label="weft total Δu")
    ax.set_xlabel("displacement of one yarn [mm]")
    ax.set_ylabel("warp tension P_wa [N]")
    ax.set_title("Tensile response")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    ax = axes[1]
    ax.plot(p, r["reaction_N"], "C3-", label="reaction force N")
    ax.set_xlabel("warp tension P_wa [N]")
    ax.set_ylabel("reaction force per crossing [N]", color="C3")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(p, 1e6 * r["contact_area_m2"], "C4--", label="contact area πab")
    ax2.set_ylabel("contact area [mm²]", color="C4")
    ax.set_title("Contact")

    ax = axes[2]
    u = r.total_energy_J
    ax.plot(p, u - u[0], "k-", lw=2, label="ΔU (stored)")
    ax.plot(p, r["work_external_J"], "C0--", label="W_ext = ∫P dΔu")
    if np.any(r["work_patch_J"] != 0):
        ax.plot(p, r["work_external_J"] + r["work_patch_J"], "C1:", label="W_ext + W_patch")
    ax.plot(p, r["energy_bending_J"] - r["energy_bending_J"][0], "C2-", lw=1, label="ΔU_bend")
    ax.plot(p, r["energy_extension_J"], "C5-", lw=1, label="U_ext")
    ax.set_xlabel("warp tension P_wa [N]")
    ax.set_ylabel("energy, whole scene [J]")
    err = np.max(np.abs(r.ledger_error())) / max(np.max(np.abs(u - u[0])), 1e-300)
    ax.set_title(f"Energy ledger (max closure error {err:.1e} of ΔU)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    title = r.scene.name + f"  (NR = {r.scene.contact.points}, α = {r.scene.load.biaxial_ratio:g})"
    if not r.complete:
        title += "  — STOPPED EARLY"
    fig.suptitle(title)
    return fig

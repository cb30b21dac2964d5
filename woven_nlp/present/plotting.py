"""Figures from results only (the library never calls plt.show())."""

from __future__ import annotations

from pathlib import Path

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
    if getattr(r, "interrupted", None):
        title += f"  — INTERRUPTED ({r.interrupted}): partial"
    elif not r.complete:
        title += "  — STOPPED EARLY"
    fig.suptitle(title)
    return fig


def plot_sensitivity(sens, outputs=None, max_panels: int = 6):
    """Normalised sensitivities d ln y / d ln p against the warp load, one panel per output
    (default: the first ``max_panels`` of the result's outputs that respond, leaving out
    the load inputs themselves and outputs whose derivatives are all zero or NaN), one
    line per parameter; rows with a degenerate point are marked. A shear sweep's: its
    shear rows against γ, the shear columns first. Returns the Figure."""
    shear = "shear_angle_deg" in sens.result.extra_columns
    keep = slice(None)
    if shear:  # the shear rows: from the first with γ ≠ 0 or a shear torque (tension_part)
        moving = ((sens.result["shear_angle_deg"] != 0.0)
                  | (sens.result["shear_torque_area_N_per_m"] != 0.0))
        keep = slice(int(np.argmax(moving)) if moving.any() else len(moving), None)
    if outputs is None:
        def responds(out):
            d = np.stack([sens.d(out, p) for p in sens.params])
            return bool(np.any(np.isfinite(d) & (d != 0.0)))

        order = sorted(sens.outputs, key=lambda o: o not in sens.result.extra_columns)
        outputs = [o for o in (order if shear else sens.outputs)
                   if o not in ("load_warp_N", "load_weft_N") and responds(o)][:max_panels]
        outputs = outputs or list(sens.outputs[:1])
    outputs = list(outputs)
    n = len(outputs)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.8 * rows), squeeze=False,
                             constrained_layout=True)
    load = (sens.result["shear_angle_deg"] if shear else sens.loads)[keep]
    flagged = np.array([bool(f) for f in sens.flags])[keep]
    for ax, out in zip(axes.ravel(), outputs):
        for k, param in enumerate(sens.params):
            ax.plot(load, sens.normalised(out, param)[keep], f"C{k % 10}-", marker=".",
                    lw=1.2, label=param)
        if np.any(flagged):
            for x in load[flagged]:
                ax.axvline(x, color="0.8", lw=0.8, zorder=0)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel(f"shear angle γ [°] at P_wa = {sens.loads[-1]:.4g} N" if shear
                      else "warp tension P_wa [N]")
        ax.set_ylabel("d ln y / d ln p")
        ax.set_title(out)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    axes.ravel()[0].legend(fontsize=7)
    title = f"{sens.scene.name}: normalised sensitivities (NR = {sens.scene.contact.points})"
    if np.any(flagged):
        title += "; grey lines: flagged increments (see the CSV)"
    fig.suptitle(title)
    return fig


def plot_parameter_ranking(ranking: dict, title: str = ""):
    """Horizontal bars of |d ln y / d ln p| per parameter (hatched: negative), one per load.

    ``ranking``: {label (e.g. "P = 5 N"): {parameter: value}}. Returns the Figure."""
    labels = list(ranking)
    params = sorted({p for r in ranking.values() for p in r},
                    key=lambda p: -max(abs(r.get(p, 0.0)) for r in ranking.values()))
    fig, ax = plt.subplots(figsize=(8, 0.3 * len(params) + 1.6), constrained_layout=True)
    height = 0.8 / len(labels)
    y = np.arange(len(params))
    for k, lab in enumerate(labels):
        v = np.array([ranking[lab].get(p, np.nan) for p in params])
        bars = ax.barh(y + k * height, np.abs(v), height, color=f"C{k}", label=lab)
        for bar, value in zip(bars, v):
            if value < 0:
                bar.set_hatch("///")
                bar.set_edgecolor("white")
    ax.set_yticks(y + 0.4 - 0.5 * height, params, fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("|d ln(strain_warp) / d ln p|")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, title="hatched: negative", title_fontsize=7)
    ax.set_title(title)
    return fig


def height_exaggeration(*geometries) -> float:
    """The factor f (1, 2, 5 × 10ⁿ) by which heights are drawn: the smallest one that makes
    the drawn height range at least a sixth of the larger in-plane extent."""
    pts = np.concatenate([y.points_m for g in geometries for y in g.yarns])
    extent = max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]))
    height = max(np.ptp(pts[:, 2]), 1e-300)
    for f in (m * 10.0**e for e in range(0, 6) for m in (1, 2, 5)):
        if f * height >= extent / 6.0:
            return f
    return 1e6


def plot_geometry(rest, loaded):
    """Yarn centrelines at rest (grey, dashed) and at the last load (warps blue, wefts red):
    a 3-D view, the warps seen along y (x–z) and the wefts seen along x (y–z), heights
    drawn × f (:func:`height_exaggeration`, stated on the axes). Returns the Figure."""
    mm = 1e3
    f = height_exaggeration(rest, loaded)
    zlabel = f"z × {f:g} [mm]"
    scale_note = f"heights exaggerated ×{f:g}" if f != 1 else "heights to scale"
    fig = plt.figure(figsize=(12, 10), constrained_layout=True)
    grid = fig.add_gridspec(3, 1, height_ratios=[2.2, 1, 1])
    ax = fig.add_subplot(grid[0], projection="3d")
    colours = {"warp": "C0", "weft": "C3"}
    for g, style in ((rest, dict(color="0.6", lw=0.8, ls="--")), (loaded, dict(lw=1.6))):
        for y in g.yarns:
            p = mm * y.points_m
            kw = dict(style) if g is rest else dict(style, color=colours[y.family])
            ax.plot(p[:, 0], p[:, 1], f * p[:, 2], **kw)
    pts = mm * np.concatenate([y.points_m for y in loaded.yarns + rest.yarns])
    ax.set_box_aspect((np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), max(f * np.ptp(pts[:, 2]), 1e-9)))
    ax.set_xlabel("x (warp direction) [mm]")
    ax.set_ylabel("y (weft direction) [mm]")
    ax.set_zlabel(zlabel)
    ax.zaxis.set_major_locator(plt.MaxNLocator(3))
    ax.set_title(f"{loaded.domain}: rest (grey, dashed) and P_warp = {loaded.load_warp_N:g} N, "
                 f"P_weft = {loaded.load_weft_N:g} N (warps blue, wefts red); {scale_note}")
    for row, fam in ((1, "warp"), (2, "weft")):
        ax = fig.add_subplot(grid[row])
        axis = 0 if fam == "warp" else 1
        for g, style in ((rest, dict(color="0.6", lw=0.8, ls="--")),
                         (loaded, dict(color=colours[fam], lw=1.4))):
            for i, y in enumerate(g.family(fam)):
                p = mm * y.points_m
                label = (f"{fam}s at {'rest' if g is rest else 'the last load'}"
                         if i == 0 else None)
                ax.plot(p[:, axis], f * p[:, 2], label=label, **style)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"{'x' if fam == 'warp' else 'y'} along the {fam}s [mm]")
        ax.set_ylabel(zlabel)
        ax.set_title(f"{fam}s seen along {'y' if fam == 'warp' else 'x'} "
                     f"({'x–z' if fam == 'warp' else 'y–z'} plane; {scale_note})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    return fig


_FIT_LABELS = {"load_warp_N": "warp tension per yarn P_wa [N]",
               "force_N": "contact force N [N]",
               "du_warp_m": ("warp elongation Δu (whole yarn)", "mm", 1e3),
               "du_weft_m": ("weft elongation Δu (whole yarn)", "mm", 1e3),
               "strain_warp": ("warp strain", "%", 1e2),
               "strain_weft": ("weft strain", "%", 1e2),
               "elongation_warp_m": ("warp elongation (gauge length)", "mm", 1e3),
               "elongation_weft_m": ("weft elongation (gauge length)", "mm", 1e3),
               "compression_m": ("yarn compression d", "µm", 1e6)}


def plot_fit(fit_result):
    """Per measured column: data (markers) against the fitted model at the measured
    loads (line), and below it the residuals data − model with ±σ. Returns the Figure."""
    curves = fit_result.curves
    n = len(curves)
    fig, axes = plt.subplots(2, n, figsize=(5 * n, 6.4), squeeze=False, sharex="col",
                             gridspec_kw={"height_ratios": [2.2, 1]}, constrained_layout=True)
    for k, c in enumerate(curves):
        name, unit, scale = _FIT_LABELS[c["column"]]
        if unit == "mm" and np.max(np.abs(c["data"])) < 1e-4:
            unit, scale = "µm", 1e6  # a weft's small contraction
        x = np.asarray(c["load"])
        top, bottom = axes[0, k], axes[1, k]
        top.plot(x, scale * c["data"], "ko", ms=4, label="data")
        top.plot(x, scale * c["model"], "C3-", lw=1.5, label="fitted model")
        top.set_ylabel(f"{name} [{unit}]")
        top.set_title(f"{Path(c['source']).name}: {c['column']}"
                      + (f" ({c['yarn']})" if c.get("yarn") else ""), fontsize=9)
        top.grid(alpha=0.3)
        top.legend(fontsize=8)
        bottom.plot(x, scale * (c["data"] - c["model"]), "ko", ms=3)
        bottom.axhline(0.0, color="C3", lw=1)
        sig = scale * c["sigma"]
        bottom.axhspan(-sig, sig, color="C0", alpha=0.15,
                       label=f"±σ ({'estimated' if c['sigma_estimated'] else 'given'})")
        bottom.set_xlabel(_FIT_LABELS[c["load_column"]])
        bottom.set_ylabel(f"data − model [{unit}]")
        bottom.grid(alpha=0.3)
        bottom.legend(fontsize=8)
    state = "" if fit_result.converged else "  — NOT CONVERGED (best point so far)"
    fig.suptitle(f"{fit_result.scene.name}: fit of {', '.join(fit_result.params)}{state}",
                 fontsize=10)
    return fig

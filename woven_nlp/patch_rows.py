"""The rows of a patch's joint Newton system beyond the yarns' own: how each yarn's
border inputs c follow from the border unknowns z_B, and the border rows r_B
(compressions, constraints, Hertz) from the yarns' border outputs e
(woven_nlp.patch_newton; docs/model.md §7).

z_B = [every yarn's heights z/L; η; λ; s] (the heights per yarn, warps first; η, λ, s
as in z); a yarn's c = [a; w; μ; λ_mean; z/L] (woven_nlp.yarn_newton.yarn_newton_function).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .contact import hertz_relative_curvatures
from .energy import FORCE_UNIT_N, XI_MARGIN
from .patch import MATERIALS, PatchModel


def yarn_border_map(model: PatchModel, comp: int, n_h: int) -> ca.DM:
    """T, constant and sparse, with every yarn's c (stacked, warps first) = T z_B: a = L s,
    w = ±σ λ_gap (the yarn's side), μ, λ_mean/(K + J) and the yarn's heights."""
    J, K = model.shape
    nc = J * K
    unit = model.length_unit_m
    gs, sign = model.g_slices, model.sign
    ng = int(model.lbg.size)
    lam0 = n_h + comp  # λ's first index in z_B, then s's
    s0 = lam0 + ng
    mean_rows = 1 if "mean_height" in gs else 0
    pieces_wa, pieces_we = len(model.layout_warp.piece_ends), len(model.layout_weft.piece_ends)
    rows, cols, vals = [], [], []
    offset = 0
    h_start = 0
    for tag, count, n_cross, pieces in (("warp", K, J, pieces_wa), ("weft", J, K, pieces_we)):
        clo = lam0 + gs[f"closure_{tag}"].start
        for q in range(count):
            for c in range(n_cross):  # a = L s
                j, k = (c, q) if tag == "warp" else (q, c)
                rows.append(offset + c)
                cols.append(s0 + (0 if tag == "warp" else nc) + k * J + j)
                vals.append(unit)
            offset += n_cross
            for c in range(n_cross):  # w = ±σ λ_gap
                j, k = (c, q) if tag == "warp" else (q, c)
                rows.append(offset + c)
                cols.append(lam0 + gs["gap"].start + k * J + j)
                vals.append(sign[j, k] if tag == "warp" else -sign[j, k])
            offset += n_cross
            for i in range(pieces):  # μ
                rows.append(offset + i)
                cols.append(clo + q * pieces + i)
                vals.append(1.0)
            offset += pieces
            if mean_rows:  # λ_mean / (K + J)
                rows.append(offset)
                cols.append(lam0 + gs["mean_height"].start)
                vals.append(1.0 / (K + J))
                offset += 1
            for c in range(n_cross):  # the yarn's heights
                rows.append(offset + c)
                cols.append(h_start + c)
                vals.append(1.0)
            offset += n_cross
            h_start += n_cross
    return ca.DM.triplet(rows, cols, ca.DM(vals), offset, s0 + 2 * nc)


def border_function(model: PatchModel, comp: int, n_e: int, n_h: int) -> ca.Function:
    """(e, z_B, p, held) ↦ (r_B, ∂r_B/∂e, ∂r_B/∂z_B, μ, g): the compressions'
    stationarity, the constraints and the Hertz rows from the yarns' border outputs e, in
    SX (elementwise and linear in e: exactly sparse, cheap Jacobians); μ = −∂𝓛/∂ξ of
    the held compressions (their bound multipliers), g every crossing's gap / L.

    ``held`` = [1 for a compression held at its Kawabata limit; 1 for an open crossing]:
    an open crossing's gap row is its multiplier's, λ = 0 (no contact force), and its
    Hertz rows hold its semi-axes at p's (they only place its mesh nodes)."""
    J, K = model.shape
    nc = J * K
    unit = model.length_unit_m
    scale = FORCE_UNIT_N * unit
    gs, ps = model.g_slices, model.p_slices
    ng = int(model.lbg.size)
    sign = model.sign
    mean_rows = 1 if "mean_height" in gs else 0
    pieces_wa, pieces_we = len(model.layout_warp.piece_ends), len(model.layout_weft.piece_ends)
    n_border = n_h + comp + ng + 2 * nc
    e = ca.SX.sym("e", n_e)
    zb = ca.SX.sym("z_border", n_border)
    p = ca.SX.sym("p", model.p_mx.numel())
    held_all = ca.SX.sym("held", comp + nc)
    held, opened = held_all[:comp], held_all[comp:]
    open_jk = ca.reshape(opened, J, K)
    mat = {name: p[ps["materials"].start + i] for i, name in enumerate(MATERIALS)}
    ne_wa = K * (3 * J + pieces_wa + mean_rows)
    e_wa = ca.reshape(e[:ne_wa], 3 * J + pieces_wa + mean_rows, K)
    e_we = ca.reshape(e[ne_wa:], 3 * K + pieces_we + mean_rows, J)
    eta = zb[n_h:n_h + comp]
    lam = zb[n_h + comp:n_h + comp + ng]
    s = zb[n_h + comp + ng:]
    a = unit * s
    a_wa, a_we = ca.reshape(a[:nc], J, K), ca.reshape(a[nc:], J, K)
    gap_lam = ca.reshape(lam[gs["gap"]], J, K)
    sg = ca.DM(sign)
    zbar_wa, zbar_we = e_wa[:J, :], e_we[:K, :]
    clo_wa, clo_we = e_wa[J:J + pieces_wa, :], e_we[K:K + pieces_we, :]
    kap_wa = e_wa[J + pieces_wa:2 * J + pieces_wa, :]
    kap_we = e_we[K + pieces_we:2 * K + pieces_we, :]
    c_wa, c_we = mat["warp.kawabata_C_m"], mat["weft.kawabata_C_m"]
    # ∇_z 𝓛 of every yarn's heights, in the order of z_B
    rows = [ca.vec(e_wa[2 * J + pieces_wa + mean_rows:, :]),
            ca.vec(e_we[2 * K + pieces_we + mean_rows:, :])]
    d_wa = d_we = 0.0
    mu = ca.SX(0, 1)
    if comp:
        xs = ca.reshape(-ca.expm1(-eta), 2 * J, K)  # per column of the group: [ξ_wa; ξ_we]
        es = ca.reshape(eta, 2 * J, K)
        # ∂/∂ξ of U_c(ξ)/(1 N·L) + λ_gap C ξ/L with U_c' = −(L_c/K) C ln(1 − ξ) = (L_c/K) C η
        # (Eq. C.5; η exactly, where 1 − ξ would round to 0)
        dw = ((mat["weft.diameter_m"] / mat["warp.kawabata_K_m_per_N"]) * c_wa
              * es[:J, :] / scale + gap_lam * c_wa / unit)
        df = ((mat["warp.diameter_m"] / mat["weft.kawabata_K_m_per_N"]) * c_we
              * es[J:, :] / scale + gap_lam * c_we / unit)
        dl_dxi = ca.vec(ca.vertcat(dw, df))
        # ∂𝓛/∂η = ∂𝓛/∂ξ · e^(−η); a held compression's row pins η at −ln ε (ξ = 1 − ε)
        rows.append((1 - held) * dl_dxi * ca.exp(-eta) + held * (eta + np.log(XI_MARGIN)))
        mu = held * -dl_dxi
        d_wa, d_we = c_wa * xs[:J, :], c_we * xs[J:, :]
    r_sum = 0.5 * (mat["warp.diameter_m"] + mat["weft.diameter_m"])
    gap = (sg * (zbar_wa - zbar_we.T) - (r_sum - d_wa - d_we)) / unit
    rows += [(1 - opened) * ca.vec(gap) + opened * ca.vec(gap_lam), ca.vec(clo_wa) / unit,
             ca.vec(clo_we) / unit]
    if mean_rows:
        rows.append((ca.sum2(e_wa[2 * J + pieces_wa, :])
                     + ca.sum2(e_we[2 * K + pieces_we, :])) / (K + J))
    # an open crossing's Hertz rows are not used: 1 N and a flat yarn stand in (no NaN)
    force = -gap_lam * FORCE_UNIT_N + open_jk * (1.0 + gap_lam * FORCE_UNIT_N)
    k_sum = sum((1.0 - mat[f"{t}.poisson_ratio"]**2) / (np.pi * mat[f"{t}.transverse_modulus_Pa"])
                for t in ("warp", "weft"))
    u_wa = 2.0 / mat["weft.diameter_m"] - ca.fmax(sg * kap_wa, 0.0)
    u_we = 2.0 / mat["warp.diameter_m"] - ca.fmax(-sg * kap_we.T, 0.0)
    u_wa = u_wa + open_jk * (2.0 / mat["weft.diameter_m"] - u_wa)
    u_we = u_we + open_jk * (2.0 / mat["warp.diameter_m"] - u_we)
    h_wa, h_we = hertz_relative_curvatures(force, k_sum, a_wa, a_we)
    both = ca.vertcat(opened, opened)
    pinned = s - p[ps["semi_axes"].start:ps["semi_axes"].stop] / unit
    rows.append((1 - both) * ca.vertcat(ca.vec(ca.log(u_wa) - ca.log(h_wa)),
                                        ca.vec(ca.log(u_we) - ca.log(h_we))) + both * pinned)
    # the Jacobians block by block: the mean row depends on every yarn, and in one
    # Jacobian of all rows it would take a colour per yarn through the Hertz rows' graph
    r = ca.vertcat(*rows)
    return ca.Function("patch_border", [e, zb, p, held_all], [
        r, ca.vertcat(*(ca.jacobian(q, e) for q in rows)),
        ca.vertcat(*(ca.jacobian(q, zb) for q in rows)), mu, ca.vec(gap)])


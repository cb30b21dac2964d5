r"""A patch's energies and displacements from its yarns' values, assembled once: for the
NLP and its outputs (woven_nlp.model.patch.build_patch) and for the sensitivities' columns
(woven_nlp.derivatives.patch_partials.outputs_from_yarns). docs/model.md §4, §5:

    d = C ξ,   U_c = Σ_crossings U_Kawabata(ξ_warp) + U_Kawabata(ξ_weft)          (Eq. C.5)
    Δu = X − X⁰,   Δu_flex = X_inext − X⁰,   Δu_ext,
    V = Σ U_bend + Σ U_ext + U_c − P_warp Σ_k f_k Δu_k − P_weft Σ_j f_j Δu_j.

The weft's load term is kept at α = 0 (P_weft = 0 there), so that ∂/∂P_weft, hence
d/dα, is exact.
"""

from __future__ import annotations

import casadi as ca

from woven_nlp.physics import kawabata

#: The yarn values the sums read (outputs of woven_nlp.model.yarn_layout.yarn_function).
SUMMED = ("bending", "extension", "projected", "inextensible", "extensional", "arc")


def compressions(xi, mat: dict, shape: tuple):
    """(d_warp, d_weft, U_c) of the compression ratios xi = (ξ_warp, ξ_weft), each of
    ``shape`` (J × K; xi None: no compression unknowns, d = 0 and U_c = 0), ``mat`` the
    materials by name."""
    if xi is None:
        return ca.MX.zeros(*shape), ca.MX.zeros(*shape), ca.MX(0)
    xi_warp, xi_weft = xi
    c_wa, c_we = mat["warp.kawabata_C_m"], mat["weft.kawabata_C_m"]
    energy = ca.sum1(ca.vec(kawabata.compression_energy_scaled(
        xi_warp, c_wa, mat["warp.kawabata_K_m_per_N"], mat["weft.diameter_m"])
        + kawabata.compression_energy_scaled(
        xi_weft, c_we, mat["weft.kawabata_K_m_per_N"], mat["warp.diameter_m"])))
    return c_wa * xi_warp, c_we * xi_weft, energy


def yarn_sum_outputs(warp: dict, weft: dict, d_warp, d_weft, u_comp, x0_warp, x0_weft,
                     load, f_warp, f_weft) -> dict:
    """The named outputs of the module docstring: ``warp`` and ``weft`` map the yarn
    values SUMMED to one column (a value per yarn); x0 the rest projections, f the load factors, load = (P_warp,
    P_weft)."""
    du_wa, du_we = warp["projected"] - x0_warp, weft["projected"] - x0_weft
    work = load[0] * ca.dot(f_warp, du_wa) + load[1] * ca.dot(f_weft, du_we)
    u_bend = ca.sum1(warp["bending"]) + ca.sum1(weft["bending"])
    u_ext = ca.sum1(warp["extension"]) + ca.sum1(weft["extension"])
    return {"projected_warp_m": warp["projected"], "projected_weft_m": weft["projected"],
            "du_warp_m": du_wa, "du_weft_m": du_we,
            "du_warp_flex_m": warp["inextensible"] - x0_warp,
            "du_weft_flex_m": weft["inextensible"] - x0_weft,
            "du_warp_ext_m": warp["extensional"], "du_weft_ext_m": weft["extensional"],
            "arc_warp_m": warp["arc"], "arc_weft_m": weft["arc"],
            "compression_warp_m": ca.vec(d_warp), "compression_weft_m": ca.vec(d_weft),
            "energy_bending_J": u_bend, "energy_extension_J": u_ext,
            "energy_compression_J": u_comp, "potential_J": u_bend + u_ext + u_comp - work}

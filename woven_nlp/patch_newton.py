r"""One load increment of a patch as one Newton solve: equilibrium and every Hertz patch.

The patch's counterpart of :mod:`woven_nlp.increment` (docs/model.md §7): on the
active set of a load path (every contact closed, every compression bound
inactive) the equilibrium and the semi-axes of all crossings are the roots of
one square system in z = (η, λ, s):

    ∇ₓ𝓛(x, λ; p(a)) = 0,        g(x; p(a)) = 0,                 𝓛 = f + λᵀg,
    ln u_c,i − ln(N_c Σk R_D(0, a_c,j², a_c,i²)) = 0,   every crossing c, i = warp, weft,

with a = L·s, N_c = −λ_gap,c, u_c,warp = 2/D_weft − max(κ_c,warp, 0) (and the
weft's likewise), Hertz's conditions in Carlson's form
(:func:`woven_nlp.contact.hertz_relative_curvatures`), and the compressions as
η = −ln(1 − ξ), so that no step crosses the Kawabata log limit.

Built per yarn, not per patch: 𝓛 splits into one term per yarn,

    𝓛_y = (U_bend + U_ext − P f_y X_y)/(1 N·L) + Σ_c w_c z̄_c/L + Σ_pieces μ closure/L,

(w_c = ±λ_gap,c, the sign of the yarn's side at crossing c), plus the
compressions' Σ_c [U_c(ξ)/(1 N·L) + λ_gap,c (d_wa + d_we)/L] and the mean-height
row. The gradient of 𝓛_y, its patch heights z̄, closures and crimp curvatures κ
are one SX ``Function`` per family (:func:`yarn_newton_function`) mapped over
the yarns; the Jacobian of the whole residual is CasADi's sparse Jacobian of
that mapped graph (exact sparsity: block diagonal per yarn, bordered by the
contact rows), and each step is one sparse LU of it in AMD order. Nothing is
expanded for the whole patch, so the build grows with the number of yarns.

Punctual contact: a is only reported; κ is (θ(+a) − θ(−a))/(2a), θ linear
between segment midpoints and the mean of its two segments on the crossing node
(:func:`woven_nlp.patch.turning_at`), and the Hertz rows are solved with the
equilibrium (block triangular).

A root is accepted as for the unit cell: ‖(∇ₓ𝓛, g)‖_∞ ≤ tol, |Hertz| ≤ patch_tol,
every N_c > 0, every a > 0, every compression strictly inside its bounds, all
finite; otherwise the caller's nested IPOPT path solves the increment.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .contact import hertz_relative_curvatures
from .energy import FORCE_UNIT_N, XI_MARGIN
from .nlp import Solution
from .patch import MATERIALS, PatchModel, YarnLayout, yarn_function
from .predictor import extrapolation_weights

#: Newton steps before the increment goes to the fallback.
MAX_STEPS = 12
#: States the load-path predictor extrapolates through (cubic, as the unit cell).
PREDICTOR_POINTS = 4
#: Solution.status of a state solved here.
STATUS = "joint Newton"


def _punctual_turning(layout: YarnLayout, th, l0, a):
    """(θ(+a) − θ(−a))/(2a) at every crossing, symbolic (patch.turning_at on floats)."""
    m = layout.size
    reach = layout.segments_per_half_wave + 2 * layout.patch_segments
    out = []
    for j, c in enumerate(layout.crossing_nodes):
        inner = layout.periodic or 0 < c < m
        node = 0.5 * (th[c % m] + th[(c - 1) % m]) if inner else th[int(c)]
        sides = []
        for idx in (np.arange(c, c + reach), np.arange(c - 1, c - 1 - reach, -1)):
            if not layout.periodic:
                idx = idx[(idx >= 0) & (idx < m)]
            idx = [int(i) for i in idx % m]
            seg = l0[idx]
            mids = ca.vertcat(0.0, ca.cumsum(seg) - 0.5 * seg)
            sides.append(ca.pw_lin(a[j], mids, ca.vertcat(node, th[idx])))
        out.append((sides[0] - sides[1]) / (2.0 * a[j]))
    return ca.vertcat(*out)


def yarn_newton_function(layout: YarnLayout, length_unit_m: float) -> ca.Function:
    """One yarn's share of the joint Newton residual and its exact Jacobian, to be mapped.

    Inputs: v = [b; a; w; μ] — the yarn's unknowns b = [θ; u/L; z/L], its semi-axes
    a (one per crossing, m), the signed gap multipliers w and the closure
    multipliers μ — and S, EA, B, the yarn's load P·f. Outputs: o = [∇_b 𝓛_y; z̄ (m);
    closure (m); κ (1/m)], the non-zeros of ∂o/∂v (column-major, sparsity
    ``jacobian_sparsity`` of the returned Function's info) and ∂𝓛_y/∂a·(1 N·L)
    (J/m, for W_patch).
    """
    base = yarn_function(layout, length_unit_m)
    m, n = layout.size, layout.crossings
    pieces = len(layout.piece_ends)
    b = ca.SX.sym("b", 2 * m + n)
    a, w, mu = ca.SX.sym("a", n), ca.SX.sym("w", n), ca.SX.sym("mu", pieces)
    arc, ea, bend_k, load = ca.SX.sym("S"), ca.SX.sym("EA"), ca.SX.sym("B"), ca.SX.sym("P")
    th, u, z = b[:m], b[m:2 * m], b[2 * m:]
    out = base(theta=th, u=u, z=z, a=a, S=arc, EA=ea, B=bend_k)
    scale = FORCE_UNIT_N * length_unit_m
    lag = ((out["bending"] + out["extension"] - load * out["projected"]) / scale
           + ca.dot(w, out["patch_height"]) / length_unit_m
           + ca.dot(mu, out["closure"]) / length_unit_m)
    if layout.patch_segments > 0:
        kappa = out["turning"]
    else:
        kappa = _punctual_turning(layout, th, out["rest_lengths"], a)
    v = ca.vertcat(b, a, w, mu)
    hess, grad = ca.hessian(lag, b)
    rest = ca.vertcat(out["patch_height"], out["closure"], kappa)
    o = ca.vertcat(grad, rest)
    # by blocks: the banded Hessian by symmetric colouring, the few border columns
    # (a, w, μ) forward and the few border rows (z̄, closures, κ) in reverse; one
    # Jacobian of o would need a colour per entry of a dense closure row
    border = ca.vertcat(a, w, mu)
    jac = ca.blockcat([[hess, ca.jacobian(grad, border)],
                       [ca.jacobian(rest, b), ca.jacobian(rest, border)]])
    fn = ca.Function("yarn_newton", [v, arc, ea, bend_k, load],
                     [o, jac.nz[:], ca.gradient(lag, a) * scale],
                     ["v", "S", "EA", "B", "P"], ["o", "jac", "dlda"])
    return fn, jac.sparsity()


class PatchNewton:
    """Joint Newton solve of (x, λ, a) of a patch at one load (module docstring)."""

    def __init__(self, model: PatchModel, tol: float, patch_tol: float):
        sc = model.scene
        self.model, self.tol, self.patch_tol = model, tol, patch_tol
        self.distributed = sc.contact.points > 1
        J, K = model.shape
        nc = J * K
        unit = model.length_unit_m
        scale = FORCE_UNIT_N * unit
        lw, lf = model.layout_warp, model.layout_weft
        nx, ng = model.x_mx.numel(), int(model.lbg.size)
        self.nx, self.ng, self.nc = nx, ng, nc
        nz = self.nz = nx + ng + 2 * nc
        gs, ps = model.g_slices, model.p_slices
        rows_wa, rows_we = 2 * lw.size + J, 2 * lf.size + K
        n_wa, n_we = rows_wa * K, rows_we * J
        comp = nx - n_wa - n_we  # the compressions, last in x (patch.build_patch)
        self.n_comp, self.comp_start = comp, n_wa + n_we
        pieces_wa, pieces_we = len(lw.piece_ends), len(lf.piece_ends)
        sign = model.sign

        # v of every yarn as a constant sparse map of z: v = T z
        def gap_index(j, k):
            return nx + gs["gap"].start + k * J + j

        rows, cols, vals = [], [], []
        offset = 0
        for tag, count, nrow, n_cross, pieces in (("warp", K, rows_wa, J, pieces_wa),
                                                   ("weft", J, rows_we, K, pieces_we)):
            base = 0 if tag == "warp" else n_wa
            clo = nx + gs[f"closure_{tag}"].start
            for q in range(count):
                for i in range(nrow):  # b
                    rows.append(offset + i); cols.append(base + q * nrow + i); vals.append(1.0)
                offset += nrow
                for c in range(n_cross):  # a = L s
                    j, k = (c, q) if tag == "warp" else (q, c)
                    s_col = nx + ng + (0 if tag == "warp" else nc) + k * J + j
                    rows.append(offset + c); cols.append(s_col); vals.append(unit)
                offset += n_cross
                for c in range(n_cross):  # w = ±σ λ_gap
                    j, k = (c, q) if tag == "warp" else (q, c)
                    rows.append(offset + c); cols.append(gap_index(j, k))
                    vals.append(sign[j, k] if tag == "warp" else -sign[j, k])
                offset += n_cross
                for i in range(pieces):  # μ
                    rows.append(offset + i); cols.append(clo + q * pieces + i); vals.append(1.0)
                offset += pieces
        n_v = offset
        select = ca.DM.triplet(rows, cols, ca.DM(vals), n_v, nz)

        z, p = ca.MX.sym("z", nz), ca.MX.sym("p", model.p_mx.numel())
        mat = {name: p[ps["materials"].start + i] for i, name in enumerate(MATERIALS)}
        load = p[ps["load"].start:ps["load"].stop]
        arc = p[ps["arc"].start:ps["arc"].stop]
        f_wa = np.asarray(sc.load.warp_factors or [1.0] * K, float)
        f_we = np.asarray(sc.load.weft_factors or [1.0] * J, float)
        load_we = load[1] if sc.load.biaxial_ratio != 0.0 else 0.0
        v_all = ca.mtimes(select, z)
        v_wa_len = K * (rows_wa + 2 * J + pieces_wa)
        fams, blocks = {}, []
        for tag, layout, count, loads, v_fam in (
                ("warp", lw, K, load[0] * ca.DM(f_wa).T, v_all[:v_wa_len]),
                ("weft", lf, J, load_we * ca.DM(f_we).T, v_all[v_wa_len:])):
            fn, sp = yarn_newton_function(layout, unit)
            d = mat[f"{tag}.diameter_m"]
            ea = mat[f"{tag}.tensile_modulus_Pa"] * np.pi * d**2 / 4
            res = fn.map(count)(v=ca.reshape(v_fam, fn.size1_in(0), count), S=arc[0 if tag == "warp" else 1],
                                EA=ea, B=mat[f"{tag}.bending_stiffness_Nm2"], P=loads)
            fams[tag] = res
            blocks.append(ca.MX(ca.diagcat(*([sp] * count)), ca.vec(res["jac"])))
        d_o_d_v = ca.diagcat(*blocks)
        o_all = ca.vertcat(ca.vec(fams["warp"]["o"]), ca.vec(fams["weft"]["o"]))

        # r = R(o, z, p): the residual from the yarns' outputs and the crossings' terms, in
        # SX (elementwise and linear in o: its Jacobians are cheap and exactly sparse)
        z_mx, p_mx = z, p
        z, p = ca.SX.sym("z", nz), ca.SX.sym("p", model.p_mx.numel())
        mat = {name: p[ps["materials"].start + i] for i, name in enumerate(MATERIALS)}
        o_sym = ca.SX.sym("o", o_all.numel())
        no_wa = K * (rows_wa + 2 * J + pieces_wa)
        o_wa = ca.reshape(o_sym[:no_wa], rows_wa + 2 * J + pieces_wa, K)
        o_we = ca.reshape(o_sym[no_wa:], rows_we + 2 * K + pieces_we, J)
        y, lam, s = z[:nx], z[nx:nx + ng], z[nx + ng:]
        a = unit * s
        a_wa, a_we = ca.reshape(a[:nc], J, K), ca.reshape(a[nc:], J, K)
        gap_lam = ca.reshape(lam[gs["gap"]], J, K)
        sg = ca.DM(sign)
        grad_parts = [ca.vec(o_wa[:rows_wa, :]), ca.vec(o_we[:rows_we, :])]
        zbar_wa = o_wa[rows_wa:rows_wa + J, :]
        zbar_we = o_we[rows_we:rows_we + K, :]
        clo_wa = o_wa[rows_wa + J:rows_wa + J + pieces_wa, :]
        clo_we = o_we[rows_we + K:rows_we + K + pieces_we, :]
        kap_wa = o_wa[rows_wa + J + pieces_wa:, :]
        kap_we = o_we[rows_we + K + pieces_we:, :]
        c_wa, c_we = mat["warp.kawabata_C_m"], mat["weft.kawabata_C_m"]
        d_wa = d_we = 0.0
        xi = ca.SX(0, 1)
        if comp:
            eta = y[n_wa + n_we:]
            xi = -ca.expm1(-eta)
            xs = ca.reshape(xi, 2 * J, K)  # per column of the group: [ξ_wa; ξ_we]
            xw, xf = xs[:J, :], xs[J:, :]
            # ∂/∂ξ of U_c(ξ)/(1 N·L) + λ_gap C ξ/L, U_c' = −(L_c/K) C ln(1 − ξ) (Eq. C.5)
            dw = (-(mat["weft.diameter_m"] / mat["warp.kawabata_K_m_per_N"]) * c_wa
                  * ca.log1p(-xw) / scale + gap_lam * c_wa / unit)
            df = (-(mat["warp.diameter_m"] / mat["weft.kawabata_K_m_per_N"]) * c_we
                  * ca.log1p(-xf) / scale + gap_lam * c_we / unit)
            grad_parts.append(ca.vec(ca.vertcat(dw, df)) * ca.exp(-eta))  # ∂𝓛/∂η
            d_wa, d_we = c_wa * xw, c_we * xf
        grad = ca.vertcat(*grad_parts)
        r_sum = 0.5 * (mat["warp.diameter_m"] + mat["weft.diameter_m"])
        gap = (sg * (zbar_wa - zbar_we.T) - (r_sum - d_wa - d_we)) / unit
        g_parts = [ca.vec(gap), ca.vec(clo_wa) / unit, ca.vec(clo_we) / unit]
        if "mean_height" in gs:
            first = np.zeros(nx)
            first[model.slices["height_warp"].reshape(K, J)[:, 0]] = 1.0
            first[model.slices["height_weft"].reshape(J, K)[:, 0]] = 1.0
            e_first = ca.DM(first) / (K + J)
            g_parts.append(ca.dot(e_first, y))
            grad = grad + e_first * lam[gs["mean_height"]]
        g = ca.vertcat(*g_parts)
        force = -gap_lam * FORCE_UNIT_N
        k_sum = sum((1.0 - yarn.poisson_ratio**2) / (np.pi * yarn.transverse_modulus_Pa)
                    for yarn in (sc.warp, sc.weft))
        u_wa = 2.0 / mat["weft.diameter_m"] - ca.fmax(sg * kap_wa, 0.0)
        u_we = 2.0 / mat["warp.diameter_m"] - ca.fmax(-sg * kap_we.T, 0.0)
        h_wa, h_we = hertz_relative_curvatures(force, k_sum, a_wa, a_we)
        hertz = ca.vertcat(ca.vec(ca.log(u_wa) - ca.log(h_wa)),
                           ca.vec(ca.log(u_we) - ca.log(h_we)))
        r_expr = ca.vertcat(grad, g, hertz)
        assemble = ca.Function("patch_residual", [o_sym, z, p],
                               [r_expr, ca.jacobian(r_expr, o_sym), ca.jacobian(r_expr, z)])
        z, p = z_mx, p_mx
        residual, dr_do, dr_dz = assemble(o_all, z, p)
        jacobian = ca.mtimes(ca.mtimes(dr_do, d_o_d_v), ca.DM(select)) + dr_dz
        pattern = jacobian.sparsity()
        perm = list(np.asarray(pattern.unite(pattern.T).amd()))
        n_kkt = nx + ng
        dz = ca.MX.zeros(nz)
        dz[perm] = -ca.solve(jacobian[perm, perm], residual[perm], "csparse")
        self._step = ca.Function("patch_newton_step", [z, p], [dz])
        self._check = ca.Function("patch_newton_check", [z, p], [ca.vertcat(
            ca.norm_inf(residual[:n_kkt]), ca.norm_inf(residual[n_kkt:]), ca.norm_1(residual))])
        self.functions = {"residual": ca.Function("patch_newton_residual", [z, p],
                                                  [residual, jacobian])}
        dlda = ca.vertcat(ca.vec(fams["warp"]["dlda"]), ca.vec(fams["weft"]["dlda"].T))
        y, lam, a = z[:nx], z[nx:nx + ng], unit * z[nx + ng:]
        xi = -ca.expm1(-y[n_wa + n_we:]) if comp else ca.MX(0, 1)
        limits = [ca.mmax(lam[gs["gap"]]), ca.mmax(-a)]
        if comp:
            limits.append(ca.mmax(xi) - (1.0 - XI_MARGIN))
        x = ca.vertcat(y[:n_wa + n_we], xi)
        self._out = ca.Function("patch_newton_outputs", [z, p], [
            x, lam, a, dlda, ca.mmax(ca.vertcat(*limits))])
        self.jacobian_nonzeros = int(pattern.nnz())

    # ----------------------------------------------------------------- points
    def start(self, x, lam_g, semi_axes) -> np.ndarray:
        """z = (η, λ, a/L) of a primal-dual point and patch (ξ beyond the limit: at it)."""
        y = np.array(x, float).ravel()
        if self.n_comp:
            c = slice(self.comp_start, None)
            y[c] = -np.log1p(-np.minimum(y[c], 1.0 - XI_MARGIN))
        return np.concatenate([y, np.ravel(lam_g),
                               np.asarray(semi_axes, float).ravel() / self.model.length_unit_m])

    def point(self, state) -> np.ndarray:
        """z of a converged state (cached on the state)."""
        if state.newton_point is None or state.newton_point.size != self.nz:
            state.newton_point = self.start(state.solution.x, state.solution.lam_g,
                                            state.semi_axes)
        return state.newton_point

    def predicted(self, history, load) -> np.ndarray | None:
        """The extrapolated z at ``load``, or None if a state has no patch (a ≤ 0 or NaN)."""
        chosen, weights = extrapolation_weights(history, load, PREDICTOR_POINTS)
        z = None
        for w, state in zip(weights, chosen):
            if not np.all(np.asarray(state.semi_axes) > 0.0):  # False for NaN too
                return None
            z = w * self.point(state) if z is None else z + w * self.point(state)
        na = self.nx + self.ng
        if not np.all(z[na:] > 0.0):  # a patch extrapolated to ≤ 0 keeps the last size
            z[na:] = self.point(chosen[0])[na:]
        return z

    # ----------------------------------------------------------------- solve
    def solve(self, p: np.ndarray, z0: np.ndarray):
        """Newton from z0 at p: (Solution, a, ∂𝓛/∂a, z) or None (module docstring)."""
        t0 = time.perf_counter()
        z = np.array(z0, float)
        for steps in range(1, MAX_STEPS + 1):
            try:
                dz = np.asarray(self._step(z, p)).ravel()
            except RuntimeError:  # a NaN in the factorised matrix
                return None
            if not np.isfinite(dz.sum()):
                return None
            z += dz
            norms = np.asarray(self._check(z, p)).ravel()
            if not np.isfinite(norms[2]):
                return None
            if norms[0] <= self.tol and norms[1] <= self.patch_tol:
                break
        else:
            return None
        x, lam_g, a, dlda, limit = (np.asarray(v).ravel() for v in self._out(z, p))
        if not (limit[0] < 0.0 and np.isfinite(x.sum() + lam_g.sum() + a.sum())):
            return None
        sol = Solution(x=x, lam_x=np.zeros(self.nx), lam_g=lam_g, objective=float("nan"),
                       success=True, status=STATUS, iterations=steps,
                       seconds=time.perf_counter() - t0)
        if not self.distributed:
            dlda = np.zeros(2 * self.nc)
        return sol, a, dlda, z

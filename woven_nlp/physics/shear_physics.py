"""In-plane shear of a woven cell: closed forms (docs/model.md §14; SI, radians).

Pure trellising of pin-jointed crossings in the symmetric frame
g_wa = (cos γ/2, sin γ/2), g_we = (sin γ/2, cos γ/2), γ the shear angle (π/2 minus the
angle between the families), λ_f = X_f/X⁰_f the macro stretch of family f:

    ψ = π/2 − γ,   p_wa = s_wa·λ_we·cos γ,   p_we = s_we·λ_wa·cos γ,   A = A₀·λ_wa·λ_we·cos γ,
    E₁₁ = (λ_wa² − 1)/2,   E₂₂ = (λ_we² − 1)/2,   E₁₂ = ½·λ_wa·λ_we·sin γ

The crossing's contact tensor 𝒦 = Σ_f (κ_f,∥ g_f⊗g_f + κ_f,⊥ n_f⊗n_f) gives the
Hertz ellipse (a ≥ b along its eigenvectors u_A, u_B) and the half-extents along the
yarns a_f = √(a²(u_A·g_f)² + b²(u_B·g_f)²). The friction torque of the Hertz
pressure turning about the contact normal is M_f = (3/8)·μ·N·a·𝓔(e), e² = 1 − b²/a².
Lateral contact of parallel yarns sets in at γ_c,f = arccos(w_f/(s_f·λ_other)) and
jams at γ_j,f = arccos((w_f − C_lat,f)/(s_f·λ_other)). The test reductions are
the picture frame and the bias extension with Cao et al. 2008's inverse
forms (their Eqs. 1–2, 10, 13, 16).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from woven_nlp.physics.contact import complete_elliptic_integrals, hertz_ellipse


# --------------------------------------------------------------------------- kinematics
def yarn_directions(shear_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit vectors (g_wa, g_we) of the symmetric frame: g_wa·g_we = sin γ."""
    c, s = math.cos(0.5 * shear_rad), math.sin(0.5 * shear_rad)
    return np.array([c, s]), np.array([s, c])


def yarn_normals(shear_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit normals (n_wa, n_we), each g_f turned by +90°."""
    g_wa, g_we = yarn_directions(shear_rad)
    return np.array([-g_wa[1], g_wa[0]]), np.array([-g_we[1], g_we[0]])


def yarn_distances(shear_rad, warp_spacing_m, weft_spacing_m, stretch_warp=1.0,
                   stretch_weft=1.0) -> tuple[float, float]:
    """Perpendicular distances (p_wa, p_we) [m] between neighbouring warps and between
    neighbouring wefts: p_wa = s_wa·λ_we·cos γ, p_we = s_we·λ_wa·cos γ."""
    c = math.cos(shear_rad)
    return warp_spacing_m * stretch_weft * c, weft_spacing_m * stretch_warp * c


def cell_area(shear_rad, warp_spacing_m, weft_spacing_m, stretch_warp=1.0, stretch_weft=1.0):
    """Current area per crossing A = A₀·λ_wa·λ_we·cos γ [m²], A₀ = s_wa·s_we."""
    return warp_spacing_m * weft_spacing_m * stretch_warp * stretch_weft * math.cos(shear_rad)


def green_strain(shear_rad, stretch_warp=1.0, stretch_weft=1.0) -> tuple[float, float, float]:
    """(E₁₁, E₂₂, E₁₂) in the reference fibre frame, E₁₂ the tensor component."""
    return (0.5 * (stretch_warp**2 - 1.0), 0.5 * (stretch_weft**2 - 1.0),
            0.5 * stretch_warp * stretch_weft * math.sin(shear_rad))


# --------------------------------------------------------------------------- contact
class ShearEllipse(NamedTuple):
    """The Hertz ellipse of a crossing under shear: semi-axes a ≥ b [m], their directions
    u_A (major), u_B (minor) in the plane, and the half-extents along the yarns [m]."""

    a: float
    b: float
    major: np.ndarray
    minor: np.ndarray
    along_warp: float
    along_weft: float


def contact_tensor(shear_rad, diameter_warp_m, crimp_curvature_warp, diameter_weft_m,
                   crimp_curvature_weft) -> np.ndarray:
    """Relative curvature tensor 𝒦 = Σ_f (κ_f,∥ g_f⊗g_f + κ_f,⊥ n_f⊗n_f) [1/m].

    κ_f,∥ = −κ_f (the crimp curvature, κ_f ≥ 0 bending round the other yarn, is concave
    on the touching side) and κ_f,⊥ = 2/D_f; at γ = 0 this is diag(2/D_we − κ_wa,
    2/D_wa − κ_we), §3's relative curvatures along the warp and the weft."""
    g = yarn_directions(shear_rad)
    n = yarn_normals(shear_rad)
    out = np.zeros((2, 2))
    for g_f, n_f, d, k in ((g[0], n[0], diameter_warp_m, crimp_curvature_warp),
                           (g[1], n[1], diameter_weft_m, crimp_curvature_weft)):
        out += -k * np.outer(g_f, g_f) + (2.0 / d) * np.outer(n_f, n_f)
    return out


def principal_curvature_terms(shear_rad, diameter_warp_m, crimp_curvature_warp,
                              diameter_weft_m, crimp_curvature_weft) -> tuple[float, float]:
    """(A + B, B − A) [1/m] of 𝒦, its eigenvalues being 2A ≤ 2B:

        A + B = ½ tr 𝒦 = ½ Σ_f (κ_f,∥ + κ_f,⊥),
        B − A = ½ √(d_wa² + d_we² + 2 d_wa d_we cos 2ψ),  d_f = κ_f,∥ − κ_f,⊥,  cos 2ψ = −cos 2γ."""
    d_wa = -crimp_curvature_warp - 2.0 / diameter_warp_m
    d_we = -crimp_curvature_weft - 2.0 / diameter_weft_m
    total = 0.5 * (2.0 / diameter_warp_m - crimp_curvature_warp
                   + 2.0 / diameter_weft_m - crimp_curvature_weft)
    cos_2psi = -math.cos(2.0 * shear_rad)
    spread = 0.5 * math.sqrt(max(d_wa**2 + d_we**2 + 2.0 * d_wa * d_we * cos_2psi, 0.0))
    return total, spread


def shear_ellipse(force_N, shear_rad, diameter_warp_m, crimp_curvature_warp, diameter_weft_m,
                  crimp_curvature_weft, E_warp, nu_warp, E_weft, nu_weft) -> ShearEllipse:
    """The Hertz ellipse of a crossing whose families meet at ψ = π/2 − γ.

    a, b are §3's (contact.hertz_ellipse with C1 = 2/D_wa, C1' = −κ_wa, C2 = 2/D_we,
    C2' = −κ_we and the angle ψ between the planes of C1 and C2); the major axis lies along
    u_A, the eigenvector of 𝒦's smaller eigenvalue 2A (angle φ_B = ½ atan2(2𝒦₁₂, 𝒦₁₁ − 𝒦₂₂)
    of u_B); a_f = √(a²(u_A·g_f)² + b²(u_B·g_f)²) is the ellipse's half-extent along g_f.
    ValueError where Hertz has no solution (A ≤ 0)."""
    ellipse = hertz_ellipse(force_N, (2.0 / diameter_warp_m, -crimp_curvature_warp,
                                      2.0 / diameter_weft_m, -crimp_curvature_weft),
                            0.5 * math.pi - shear_rad, E_warp, nu_warp, E_weft, nu_weft)
    k = contact_tensor(shear_rad, diameter_warp_m, crimp_curvature_warp, diameter_weft_m,
                       crimp_curvature_weft)
    phi = 0.5 * math.atan2(2.0 * k[0, 1], k[0, 0] - k[1, 1])
    minor = np.array([math.cos(phi), math.sin(phi)])
    major = np.array([-minor[1], minor[0]])
    g_wa, g_we = yarn_directions(shear_rad)

    def extent(g):
        return math.sqrt((ellipse.a * (major @ g)) ** 2 + (ellipse.b * (minor @ g)) ** 2)

    return ShearEllipse(ellipse.a, ellipse.b, major, minor, extent(g_wa), extent(g_we))


# --------------------------------------------------------------------------- friction
def elliptic_e(axis_ratio: float) -> float:
    """𝓔(e) = ∫₀^{π/2} √(1 − e² sin² t) dt with e² = 1 − k'², k' = b/a ∈ [0, 1] (the AGM of
    contact.complete_elliptic_integrals; k' = 0 gives 𝓔 = 1)."""
    if axis_ratio <= 0.0:
        return 1.0
    return complete_elliptic_integrals(min(float(axis_ratio), 1.0))[1]


def friction_torque(mu: float, force_N: float, a_m: float, b_m: float) -> float:
    """Coulomb friction torque [N·m] of the Hertz pressure turning about its normal:

        M_f = μ ∫ p r dA = (3/8)·μ·N·a·𝓔(e),   e² = 1 − b²/a²,

    from ∫₀¹ ρ²√(1−ρ²) dρ = π/16 and ∫₀^{2π} √(a² cos² φ + b² sin² φ) dφ = 4a𝓔(e).
    Circle (3π/16)μNa; line (b → 0) (3/8)μNa. a, b in either order."""
    major, minor = max(a_m, b_m), min(a_m, b_m)
    if not (math.isfinite(major) and math.isfinite(minor)):
        return math.nan  # no Hertz ellipse
    if force_N <= 0.0 or major <= 0.0:
        return 0.0
    return 0.375 * mu * force_N * major * elliptic_e(minor / major)


def ring_friction_torque(mu: float, force_N: float, a_m: float, b_m: float, rings: int) -> float:
    """The test-only ring form of :func:`friction_torque` with exact load shares:

        M_f⁽ᴺᴿ⁾ = μ N a (2𝓔/π) Σₚ ρ̄ₚ [W(ρₚ⁺) − W(ρₚ⁻)],   W(ρ) = 1 − (1 − ρ²)^{3/2},

    NR rings of width 1/NR in the elliptic radius ρ, ρ̄ₚ their mid-radii."""
    major, minor = max(a_m, b_m), min(a_m, b_m)
    if force_N <= 0.0 or major <= 0.0:
        return 0.0
    edges = np.linspace(0.0, 1.0, rings + 1)
    load = 1.0 - (1.0 - edges**2) ** 1.5
    mids = 0.5 * (edges[1:] + edges[:-1])
    mean_radius = float(np.sum(mids * np.diff(load)))
    return mu * force_N * major * (2.0 * elliptic_e(minor / major) / math.pi) * mean_radius


# --------------------------------------------------------------------------- locking
def lock_angle(width_m: float, spacing_m: float, stretch_other: float = 1.0) -> float:
    """Onset of lateral contact of family f, γ_c,f = arccos(w_f/(s_f·λ_other)) [rad]."""
    return math.acos(min(width_m / (spacing_m * stretch_other), 1.0))


def jam_angle(width_m: float, lateral_C_m: float, spacing_m: float,
              stretch_other: float = 1.0) -> float:
    """Jamming of family f, where the in-plane Kawabata law's log makes q unbounded:
    γ_j,f = arccos((w_f − C_lat,f)/(s_f·λ_other)) [rad]."""
    return math.acos(min((width_m - lateral_C_m) / (spacing_m * stretch_other), 1.0))


# --------------------------------------------------------------------------- stresses
def pk2_stress(torque_area_N_per_m, shear_rad, load_warp_N, load_weft_N, warp_spacing_m,
               weft_spacing_m, stretch_warp=1.0, stretch_weft=1.0) -> tuple[float, float, float]:
    """Second Piola–Kirchhoff membrane stress (S₁₁, S₂₂, S₁₂) [N/m] in the fibre frame, from
    S:Ė = (P_wa/s_wa)λ̇_wa + (P_we/s_we)λ̇_we + C_s·γ̇:

        S₁₂ = C_s/(λ_wa λ_we cos γ),  S₁₁ = P_wa/(s_wa λ_wa) − S₁₂ (λ_we/λ_wa) sin γ,
        S₂₂ = P_we/(s_we λ_we) − S₁₂ (λ_wa/λ_we) sin γ."""
    s12 = torque_area_N_per_m / (stretch_warp * stretch_weft * math.cos(shear_rad))
    sin = math.sin(shear_rad)
    s11 = load_warp_N / (warp_spacing_m * stretch_warp) - s12 * stretch_weft / stretch_warp * sin
    s22 = load_weft_N / (weft_spacing_m * stretch_weft) - s12 * stretch_warp / stretch_weft * sin
    return s11, s22, s12


def shear_force(torque_area_N_per_m, shear_rad):
    """Normalised shear force F_sh = C_s/cos γ [N/m] (Cao 2008 Eq. 17)."""
    return torque_area_N_per_m / np.cos(shear_rad)


# --------------------------------------------------------------------------- test reductions
def picture_frame(torque_area_N_per_m, shear_rad, frame_side_m, fabric_side_m):
    """Picture frame of pin-to-pin side L_pf holding a fabric of side L_fab, θ = π/4 − γ/2:
    crosshead displacement u_pf = 2 L_pf (cos θ − cos π/4) [m] and force
    F_pf = 2 cos θ · F_sh · L_fab²/L_pf [N] (Cao Eqs. 1–3, 10)."""
    theta = 0.25 * np.pi - 0.5 * np.asarray(shear_rad, float)
    u = 2.0 * frame_side_m * (np.cos(theta) - math.cos(0.25 * math.pi))
    force = 2.0 * np.cos(theta) * shear_force(torque_area_N_per_m, shear_rad) \
        * fabric_side_m**2 / frame_side_m
    return u, force


def picture_frame_inverse(displacement_m, force_N, frame_side_m, fabric_side_m):
    """Cao's reduction of a picture-frame test: γ = π/2 − 2 arccos(1/√2 + u/(2 L_pf)) (Eqs.
    1–2) and C_s = F·L_pf·cos γ/(2 cos θ·L_fab²) (Eq. 10 with F_sh = C_s/cos γ)."""
    theta = np.arccos(math.sqrt(0.5) + np.asarray(displacement_m, float) / (2.0 * frame_side_m))
    gamma = 0.5 * np.pi - 2.0 * theta
    return gamma, np.asarray(force_N) * frame_side_m * np.cos(gamma) / (
        2.0 * np.cos(theta) * fabric_side_m**2)


def _half_angle_weights(gammas, i):
    """Linear-interpolation weights of C_s(γᵢ/2) on the rows ``gammas`` (increasing; clamped
    below the first row): ((j, w_j), (j + 1, w_{j+1}))."""
    half = 0.5 * gammas[i]
    if half <= gammas[0]:
        return (0, 1.0), (0, 0.0)
    j = min(int(np.searchsorted(gammas, half, side="right")) - 1, len(gammas) - 2)
    t = (half - gammas[j]) / (gammas[j + 1] - gammas[j])
    return (j, 1.0 - t), (j + 1, t)


def bias_extension(torque_area_N_per_m, shear_rad, length_m, width_m):
    """Bias extension of a H_b × W_b sample in Cao's three zones, γ increasing:
    u_be = (H_b − W_b)(√2 cos θ − 1) [m] and

        F_be = W_b [(2H_b − 3W_b)·C_s(γ) + W_b·C_s(γ/2)] / [(H_b − W_b)(cos γ/2 − sin γ/2)] [N],

    the forward form of Cao Eq. 16, C_s(γ/2) interpolated linearly on the given rows."""
    gammas = np.asarray(shear_rad, float)
    cs = np.asarray(torque_area_N_per_m, float)
    h, w = length_m, width_m
    u = (h - w) * (math.sqrt(2.0) * np.cos(0.25 * np.pi - 0.5 * gammas) - 1.0)
    half = np.array([sum(wt * cs[j] for j, wt in _half_angle_weights(gammas, i))
                     for i in range(len(gammas))])
    force = w * ((2.0 * h - 3.0 * w) * cs + w * half) / (
        (h - w) * (np.cos(0.5 * gammas) - np.sin(0.5 * gammas)))
    return u, force


def bias_extension_inverse(displacement_m, force_N, length_m, width_m):
    """Cao's reduction of a bias-extension test: γ = π/2 − 2 arccos((D + u)/(√2 D)), D = H_b − W_b
    (Eq. 13), and, row by row in increasing γ (Eq. 16),

        C_s(γ) = [(H_b/W_b − 1)·F·(cos γ/2 − sin γ/2) − W_b·C_s(γ/2)] / (2H_b − 3W_b),

    C_s(γ/2) interpolated linearly on the rows already reduced (the row itself where γ/2
    lies in its own interval, solved for: the exact inverse of :func:`bias_extension`)."""
    h, w = length_m, width_m
    d = h - w
    gammas = 0.5 * np.pi - 2.0 * np.arccos((d + np.asarray(displacement_m, float))
                                           / (math.sqrt(2.0) * d))
    force = np.asarray(force_N, float)
    cs = np.zeros_like(gammas)
    for i in range(len(gammas)):
        rhs = (h / w - 1.0) * force[i] * (math.cos(0.5 * gammas[i]) - math.sin(0.5 * gammas[i]))
        own, known = 0.0, 0.0
        for j, wt in _half_angle_weights(gammas, i):
            if j == i:
                own += wt
            else:
                known += wt * cs[j]
        cs[i] = (rhs - w * known) / (2.0 * h - 3.0 * w + w * own)
    return gammas, cs

r"""The energy and kinematics of a chain of straight segments, stated once for every domain
(docs/model.md §2, paper Appendix C).

Segment i has reference length ℓ⁰ᵢ, angle θᵢ and axial stretch Δuᵢ = uᵢ − uᵢ₋₁, so that
ℓᵢ = ℓ⁰ᵢ + Δuᵢ. Segment i counts mᵢ times and the node before it (between the previous
segment, θ₋ and ℓ⁰₋, and segment i) nᵢ times:

    U_ext  = Σ mᵢ ½ (EA/ℓ⁰ᵢ) Δuᵢ²                                        (Eq. C.3)
    U_bend = Σ nᵢ ½ (B/ℓ̄ᵢ) (θᵢ − θ₋,ᵢ)²,   ℓ̄ᵢ = ½ (ℓ⁰ᵢ + ℓ⁰₋,ᵢ)             (Eq. C.4)
    X = Σ mᵢ ℓᵢ cos θᵢ,   h = Σ mᵢ ℓᵢ sin θᵢ,   X_f = Σ mᵢ ℓ⁰ᵢ cos θᵢ,   Δu_ex = Σ mᵢ Δuᵢ cos θᵢ,   S = Σ mᵢ ℓᵢ

(X − X_f = Δu_ex exactly, Eq. 12). A patch's whole yarn has every m and n equal to 1
(woven_nlp.model.yarn_layout); the unit cell's reduced half-wave counts each reduced segment
and interior node twice, and its crown kink, between θ₀ and its mirror −θ₀, once
(woven_nlp.model.chain).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass
class ChainTerms:
    """The sums of the module docstring (SX), and the segments' current lengths and rises."""

    lengths: ca.SX
    rises: ca.SX            # ℓᵢ sin θᵢ
    rise: ca.SX             # h = Σ mᵢ ℓᵢ sin θᵢ
    bending: ca.SX
    extension: ca.SX
    projected: ca.SX        # X
    inextensible: ca.SX     # X_f
    extensional: ca.SX      # Δu_ex
    arc: ca.SX              # S


def chain_terms(theta, stretch, rest_lengths, theta_before, rest_before, axial_stiffness,
                bending_stiffness, segment_counts=1.0, node_counts=1.0) -> ChainTerms:
    """The module docstring's sums for angles θ, stretches Δu (m), reference lengths ℓ⁰
    (m), and at each segment's first node the angle θ₋ and reference length ℓ⁰₋ before
    it; EA (N), B (N·m²); mᵢ (``segment_counts``) and nᵢ (``node_counts``), one per
    segment (None: every count 1)."""
    def counted(counts, terms):
        return terms if counts is None else ca.DM(counts) * terms

    def shared(coefficients):  # segments of equal ℓ⁰ share one expression (SX)
        return ca.cse(coefficients) if isinstance(coefficients, ca.SX) else coefficients

    lengths = rest_lengths + stretch
    c, s = ca.cos(theta), ca.sin(theta)
    rises = lengths * s
    # ½ B/ℓ̄ Δθ² = B/(ℓ⁰ + ℓ⁰₋) Δθ²
    bending = ca.sum1(counted(node_counts, shared(bending_stiffness / (rest_lengths + rest_before))
                              * (theta - theta_before) ** 2))
    return ChainTerms(
        lengths=lengths, rises=rises, rise=ca.sum1(counted(segment_counts, rises)),
        bending=bending,
        extension=ca.sum1(counted(segment_counts, shared(0.5 * axial_stiffness / rest_lengths)
                                  * stretch**2)),
        projected=ca.sum1(counted(segment_counts, lengths * c)),
        inextensible=ca.sum1(counted(segment_counts, rest_lengths * c)),
        extensional=ca.sum1(counted(segment_counts, stretch * c)),
        arc=ca.sum1(counted(segment_counts, lengths)))

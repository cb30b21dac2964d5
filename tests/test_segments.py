"""The chain energy stated once (woven_nlp.segments): against closed forms, and the unit
cell's reduced half-wave against the whole period it stands for."""

import casadi as ca
import numpy as np
import pytest

from woven_nlp.chain import HalfWaveLayout, half_wave
from woven_nlp.segments import chain_terms

B, EA = 0.31e-6, 5.0e2


def evaluate(terms):
    return {k: float(ca.evalf(getattr(terms, k))) for k in
            ("bending", "extension", "projected", "inextensible", "extensional", "arc")}


def test_a_polygon_on_a_circle_has_the_arc_s_bending_energy():
    """n equal segments turning by ℓ/R at every node of a closed ring: U = ½ B (2πR)/R²."""
    radius, n = 3e-3, 64
    length = 2 * np.pi * radius / n
    theta = ca.DM(np.arange(n) * length / radius)
    l0 = ca.DM(np.full(n, length))
    before = ca.vertcat(theta[-1] - 2 * np.pi, theta[:-1])
    terms = evaluate(chain_terms(theta, ca.DM.zeros(n), l0, before, l0, EA, B))
    assert terms["bending"] == pytest.approx(0.5 * B * 2 * np.pi / radius, rel=1e-12)
    assert terms["extension"] == 0.0
    assert terms["projected"] == pytest.approx(0.0, abs=1e-15)  # a closed ring
    assert terms["arc"] == pytest.approx(2 * np.pi * radius, rel=1e-12)


def test_a_straight_stretched_bar_has_the_spring_s_energy_and_projection():
    n, length, angle, stretch = 5, 1e-3, 0.3, 2e-6
    theta = ca.DM(np.full(n, angle))
    l0, du = ca.DM(np.full(n, length)), ca.DM(np.full(n, stretch))
    terms = evaluate(chain_terms(theta, du, l0, theta, l0, EA, B))
    assert terms["bending"] == 0.0
    assert terms["extension"] == pytest.approx(n * 0.5 * EA / length * stretch**2, rel=1e-12)
    assert terms["projected"] == pytest.approx(n * (length + stretch) * np.cos(angle), rel=1e-12)
    assert terms["projected"] - terms["inextensible"] == pytest.approx(
        terms["extensional"], rel=1e-9)  # X − X_f = Δu_ex (Eq. 12)


@pytest.mark.parametrize("segments", [6, 7])
@pytest.mark.parametrize("points", [1, 4, 5])
def test_the_reduced_half_wave_counts_as_its_whole_period(segments, points):
    """The cell's reduced chain with its multiplicities equals half of the whole period
    it stands for (every count 1): the half-wave repeats its segments in reverse, and the
    next half-wave climbs (−θ), with the crown and trough kinks between them."""
    layout = HalfWaveLayout(segments, points)
    r = layout.size
    rng = np.random.default_rng(segments * 10 + points)
    theta = rng.uniform(0.05, 0.4, r)
    disp = np.cumsum(rng.uniform(1e-7, 1e-6, r))
    arc, a = 1.5e-3, 0.1e-3
    hw = half_wave(layout, ca.DM(theta), ca.DM(disp), arc, a, EA, B)
    l0 = np.asarray(ca.evalf(hw.rest_lengths)).ravel()
    du = np.diff(np.r_[0.0, disp])
    back = slice(r - 2, None, -1) if segments % 2 else slice(None, None, -1)
    th_half = np.r_[theta, theta[back]]
    l0_half, du_half = np.r_[l0, l0[back]], np.r_[du, du[back]]
    th_full, l0_full = np.r_[th_half, -th_half], np.r_[l0_half, l0_half]
    du_full = np.r_[du_half, du_half]
    whole = evaluate(chain_terms(ca.DM(th_full), ca.DM(du_full), ca.DM(l0_full),
                                 ca.DM(np.roll(th_full, 1)), ca.DM(np.roll(l0_full, 1)), EA, B))
    assert 2 * float(ca.evalf(hw.bending_energy)) == pytest.approx(whole["bending"], rel=1e-12)
    assert 2 * float(ca.evalf(hw.extension_energy)) == pytest.approx(whole["extension"], rel=1e-12)
    assert 2 * float(ca.evalf(hw.projected_length)) == pytest.approx(whole["projected"], rel=1e-12)
    assert 2 * float(ca.evalf(hw.arc_length)) == pytest.approx(whole["arc"], rel=1e-12)
    # the half-wave's rise: the sum of its own segments' ℓ sin θ (half of it climbs back)
    lengths = l0_half + du_half
    assert float(ca.evalf(hw.rise)) == pytest.approx(
        float(np.sum(lengths * np.sin(th_half))), rel=1e-12)

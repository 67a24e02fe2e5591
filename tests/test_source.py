"""Tests of the source, noise, heralding and fidelity model.

Reference: SPEC.md section 4 (worked table, closed forms, legacy single-pair probability); the
literal state construction is the reference for the polynomial path.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from qsatnet import constants
from qsatnet.errors import QsatnetError
from qsatnet.source import (
    SourceModel,
    dark_click_probability,
    evaluate_pair,
    fock_amplitudes,
    heralded_state_reference,
    pair_polynomials,
    success_and_fidelity_reference,
)

N_S = 0.0078

# SPEC.md section 4, worked values: (eta_a, eta_b, p_dark, normalization, p_succ, fidelity).
WORKED_TABLE = [
    (0.1, 0.1, 0.0, "physical", 1.58633e-4, 0.98940),
    (0.1, 0.1, 1.2e-5, "physical", 1.58697e-4, 0.98909),
    (0.2609, 0.0360, 1.2e-5, "physical", 1.48654e-4, 0.98925),
    (0.1, 0.1, 1e-3, "physical", 1.67880e-4, 0.94728),
    (0.1, 0.1, 1e-2, "physical", 6.01187e-4, 0.44122),
    (0.5, 0.5, 0.0, "physical", 3.89147e-3, 0.99239),
    (0.1, 0.1, 0.0, "legacy", 1.31343e-4, 0.98882),
]
# Six significant figures in the table: half a unit of the last digit, relative.
TABLE_P_SUCC_RTOL = 1e-5
TABLE_FIDELITY_ATOL = 5e-6
# Both paths are exact; they may differ only by floating-point rounding.
PATH_AGREEMENT_RTOL = 1e-10


@pytest.mark.parametrize(("eta_a", "eta_b", "p_dark", "norm", "p_succ", "fidelity"), WORKED_TABLE)
def test_reference_matches_worked_table(eta_a, eta_b, p_dark, norm, p_succ, fidelity):
    amplitudes = fock_amplitudes(N_S, norm)
    got_p, got_f = success_and_fidelity_reference(eta_a, eta_b, p_dark, amplitudes)
    assert_allclose(got_p, p_succ, rtol=TABLE_P_SUCC_RTOL)
    assert_allclose(got_f, fidelity, rtol=0, atol=TABLE_FIDELITY_ATOL)


@pytest.mark.parametrize(("eta_a", "eta_b", "p_dark", "norm", "p_succ", "fidelity"), WORKED_TABLE)
def test_polynomials_match_worked_table(eta_a, eta_b, p_dark, norm, p_succ, fidelity):
    succ, phi = pair_polynomials(fock_amplitudes(N_S, norm), p_dark)
    got_p, got_f = evaluate_pair(succ, phi, eta_a, eta_b)
    assert_allclose(got_p, p_succ, rtol=TABLE_P_SUCC_RTOL)
    assert_allclose(got_f, fidelity, rtol=0, atol=TABLE_FIDELITY_ATOL)


def test_source_model_matches_worked_table_row():
    model = SourceModel.from_parameters(N_S, "physical", p_dark=1.2e-5)
    rate, fidelity = model.rate_and_fidelity(0.2609, 0.0360)
    assert_allclose(rate, constants.REPETITION_RATE_HZ * 1.48654e-4, rtol=TABLE_P_SUCC_RTOL)
    assert_allclose(fidelity, 0.98925, rtol=0, atol=TABLE_FIDELITY_ATOL)


@pytest.mark.parametrize(("eta_a", "eta_b"), [(0.1, 0.1), (0.2609, 0.036), (0.7, 0.3), (1.0, 0.5)])
def test_closed_form_without_background_or_double_pairs(eta_a, eta_b):
    # SPEC.md section 4: P_d = 0, c2 = 0 gives
    # P_succ = 2 c0^2 c1^2 eta_A eta_B + 4 c1^4 eta_A (1-eta_A) eta_B (1-eta_B).
    # The coherent part 2 c0^2 c1^2 eta_A eta_B |Phi+><Phi+| is spread with the white part
    # c1^4 x y per basis state, so F = (2 c0^2 + c1^2 y) / (2 c0^2 + 4 c1^2 y).
    c0, c1 = 0.9, 0.3
    amplitudes = np.array([c0, c1, 0.0])
    x = eta_a * eta_b
    y = (1 - eta_a) * (1 - eta_b)
    p_expected = 2 * c0**2 * c1**2 * x + 4 * c1**4 * x * y
    f_expected = (2 * c0**2 + c1**2 * y) / (2 * c0**2 + 4 * c1**2 * y)

    p_ref, f_ref = success_and_fidelity_reference(eta_a, eta_b, 0.0, amplitudes)
    p_poly, f_poly = evaluate_pair(*pair_polynomials(amplitudes, 0.0), eta_a, eta_b)
    assert_allclose([p_ref, p_poly], p_expected, rtol=1e-13)
    assert_allclose([f_ref, f_poly], f_expected, rtol=1e-13)


@pytest.mark.parametrize(("eta_a", "eta_b"), [(0.1, 0.1), (0.5, 0.5), (0.9, 0.2)])
def test_hh_vv_coherence_includes_shared_environments(eta_a, eta_b):
    # SPEC.md section 4, coherence remark. At P_d = 0, HH and VV branches interfere when their
    # lost photons left the same environment state: (1,0)/(0,1) pairs [vacuum], (2,0)/(1,1) and
    # (1,1)/(0,2) [one lost photon per side], (2,1)/(1,2) [two per side]. Summing them gives
    # rho[HH, VV] = eta_A eta_B c1^2 (c0 + 2 c2 (1-eta_A)(1-eta_B))^2. Keeping only the vacuum
    # term would give eta_A eta_B c0^2 c1^2 and lower the fidelity by about 1e-2 at eta = 0.1.
    c = fock_amplitudes(N_S)
    y = (1 - eta_a) * (1 - eta_b)
    rho = heralded_state_reference(eta_a, eta_b, 0.0, c)
    assert_allclose(rho[0, 3], eta_a * eta_b * c[1] ** 2 * (c[0] + 2 * c[2] * y) ** 2, rtol=1e-13)
    assert_allclose(rho, rho.T, rtol=0, atol=1e-18)
    off_block = rho.copy()
    off_block[0, 3] = off_block[3, 0] = 0.0
    assert_allclose(off_block, np.diag(np.diag(rho)), rtol=0, atol=0)


def test_lossless_link_closed_form():
    # At eta = 1 and P_d = 0 only |1,0> and |0,1> herald coherently, and |2,0>, |0,2> click as
    # HH and VV: P_succ = 2 c0^2 (c1^2 + c2^2), F = (2 c1^2 + c2^2) / (2 c1^2 + 2 c2^2).
    c0, c1, c2 = fock_amplitudes(N_S)
    p_succ, fidelity = success_and_fidelity_reference(1.0, 1.0, 0.0, [c0, c1, c2])
    assert_allclose(p_succ, 2 * c0**2 * (c1**2 + c2**2), rtol=1e-13)
    assert_allclose(fidelity, (2 * c1**2 + c2**2) / (2 * c1**2 + 2 * c2**2), rtol=1e-13)


def test_legacy_single_pair_probability():
    # SPEC.md section 4: 2 c0'^2 c1'^2 = 0.012591 for N_s = 0.0078 (five significant figures).
    c0, c1, _ = fock_amplitudes(N_S, "legacy")
    assert_allclose(2 * c0**2 * c1**2, 0.012591, rtol=5e-5)


def test_physical_amplitudes_have_unit_norm_and_thermal_ratios():
    c = fock_amplitudes(N_S, "physical")
    assert_allclose(np.sum(c**2), 1.0, rtol=1e-15)
    # Thermal statistics: c_{n+1} / c_n = sqrt(N_s / (N_s + 1)), unchanged by the rescaling.
    assert_allclose(c[1:] / c[:-1], np.sqrt(N_S / (N_S + 1)), rtol=1e-14)


def test_fidelity_high_at_low_background_and_falls_with_background():
    amplitudes = fock_amplitudes(N_S)
    p_darks = np.array([0.0, 1e-6, 1.2e-5, 1e-4, 1e-3, 1e-2])
    fidelities = np.array(
        [success_and_fidelity_reference(0.1, 0.1, p, amplitudes)[1] for p in p_darks]
    )
    assert 0.9 < fidelities[0] < 1.0
    assert 0.9 < fidelities[2] < 1.0
    assert np.all(np.diff(fidelities) < 0)


@pytest.mark.parametrize(("eta_a", "eta_b", "p_dark"), [(0.2609, 0.036, 1.2e-5), (0.8, 0.05, 1e-3)])
def test_swapping_stations_leaves_result_unchanged(eta_a, eta_b, p_dark):
    amplitudes = fock_amplitudes(N_S)
    forward = success_and_fidelity_reference(eta_a, eta_b, p_dark, amplitudes)
    backward = success_and_fidelity_reference(eta_b, eta_a, p_dark, amplitudes)
    assert_allclose(forward, backward, rtol=1e-13)
    succ, phi = pair_polynomials(amplitudes, p_dark)
    assert_allclose(succ, succ.T, rtol=1e-13, atol=1e-30)
    assert_allclose(phi, phi.T, rtol=1e-13, atol=1e-30)


@settings(max_examples=60, deadline=None)
@given(
    eta_a=st.floats(0.0, 1.0),
    eta_b=st.floats(0.0, 1.0),
    p_dark=st.floats(0.0, 0.05),
    norm=st.sampled_from(["physical", "legacy"]),
    n_s=st.floats(1e-4, 0.5),
)
def test_polynomial_path_matches_reference(eta_a, eta_b, p_dark, norm, n_s):
    amplitudes = fock_amplitudes(n_s, norm)
    p_ref, f_ref = success_and_fidelity_reference(eta_a, eta_b, p_dark, amplitudes)
    succ, phi = pair_polynomials(amplitudes, p_dark)
    p_poly, f_poly = evaluate_pair(succ, phi, eta_a, eta_b)
    # Both vanish exactly when no light arrives and there is no background; absolute floor for
    # the cancellation of the alternating binomial expansion at tiny eta.
    assert_allclose(p_poly, p_ref, rtol=PATH_AGREEMENT_RTOL, atol=1e-20)
    if p_ref > 1e-12:
        assert_allclose(f_poly, f_ref, rtol=PATH_AGREEMENT_RTOL)


def test_evaluate_pair_broadcasts_over_link_arrays():
    amplitudes = fock_amplitudes(N_S)
    p_dark = 1.2e-5
    succ, phi = pair_polynomials(amplitudes, p_dark)
    rng = np.random.default_rng(0)
    eta_a = rng.uniform(0.0, 0.3, size=(3, 1, 4))
    eta_b = rng.uniform(0.0, 0.3, size=(5, 1))
    p_succ, fidelity = evaluate_pair(succ, phi, eta_a, eta_b)
    assert p_succ.shape == fidelity.shape == (3, 5, 4)
    a, b = np.broadcast_arrays(eta_a, eta_b)
    expected = np.array(
        [
            success_and_fidelity_reference(x, y, p_dark, amplitudes)
            for x, y in zip(a.ravel(), b.ravel())
        ]
    )
    assert_allclose(p_succ.ravel(), expected[:, 0], rtol=PATH_AGREEMENT_RTOL)
    assert_allclose(fidelity.ravel(), expected[:, 1], rtol=PATH_AGREEMENT_RTOL)


def test_coefficient_arrays_are_plain_float64():
    succ, phi = pair_polynomials(fock_amplitudes(N_S), 1.2e-5)
    for coeffs in (succ, phi):
        assert coeffs.shape == (5, 5)
        assert coeffs.dtype == np.float64
        assert coeffs.flags.c_contiguous


def test_no_light_no_background_gives_nan_fidelity():
    succ, phi = pair_polynomials(fock_amplitudes(N_S), 0.0)
    p_succ, fidelity = evaluate_pair(succ, phi, np.array([0.0, 0.1]), np.array([0.3, 0.1]))
    assert_allclose(p_succ[0], 0.0, rtol=0, atol=0)
    assert np.isnan(fidelity[0])
    assert np.isfinite(fidelity[1])


def test_default_dark_click_probability():
    # SPEC.md section 4: P_d ~ 1.2e-5; exactly pi * 1e-24 J / (h c / 737 nm) = 1.16558e-5.
    assert_allclose(dark_click_probability(), 1.16558e-5, rtol=1e-5)
    assert_allclose(SourceModel.from_parameters().p_dark, 1.16558e-5, rtol=1e-5)


def test_dark_click_probability_scales_with_aperture_area():
    assert_allclose(
        dark_click_probability(rx_radius_m=0.5), dark_click_probability() / 4, rtol=1e-14
    )


def test_unknown_normalization_is_rejected():
    with pytest.raises(QsatnetError, match="'unit'"):
        fock_amplitudes(N_S, "unit")
    with pytest.raises(QsatnetError, match="'unit'"):
        SourceModel.from_parameters(normalization="unit")


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda: fock_amplitudes(-0.1), "-0.1"),
        (lambda: success_and_fidelity_reference(1.2, 0.1, 0.0, [1, 0, 0]), "eta_a = 1.2"),
        (lambda: pair_polynomials([1.0, 0.0], 0.0), "three"),
        (lambda: pair_polynomials([1.0, 0.0, 0.0], 1.0), "p_dark = 1.0"),
        (lambda: dark_click_probability(fov_sr=-1.0), "fov_sr"),
        (lambda: evaluate_pair(np.zeros((5, 5)), np.zeros((5, 5)), [0.5, 1.5], 0.1), "eta_a"),
        (lambda: evaluate_pair(np.zeros((4, 4)), np.zeros((5, 5)), 0.5, 0.1), "(4, 4)"),
    ],
)
def test_bad_input_is_rejected_with_the_value(call, fragment):
    with pytest.raises(QsatnetError) as excinfo:
        call()
    assert fragment in str(excinfo.value)

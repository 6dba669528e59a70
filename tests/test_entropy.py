"""Tests for the spatial entropy of an exponential density on a disc (paper eq. 12-16)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from swarmtrack.env.entropy import entropy_distance, entropy_supremum, spatial_entropy


def _quad_entropy(lam: float, radius: float) -> float:
    """-int p ln p dA by quadrature, with K = 1 / int exp(-lam rho) 2 pi rho d rho also by quadrature."""
    x = abs(lam * radius)
    # Breakpoints where the density changes on its own scale 1/|lam| (near 0 for lam > 0, near R if < 0).
    offsets = [k / abs(lam) for k in (1.0, 5.0, 20.0, 60.0)] if x > 1 else []
    pts = [o if lam > 0 else radius - o for o in offsets if o < radius] or None

    def density_shape(r: float) -> float:
        return math.exp(-lam * r)

    z = quad(
        lambda r: density_shape(r) * 2 * math.pi * r, 0, radius, points=pts, epsabs=0, epsrel=1e-13, limit=200
    )[0]
    ln_k = -math.log(z)
    k = math.exp(ln_k)
    return quad(
        lambda r: -k * density_shape(r) * (ln_k - lam * r) * 2 * math.pi * r,
        0,
        radius,
        points=pts,
        epsabs=0,
        epsrel=1e-13,
        limit=200,
    )[0]


@pytest.mark.parametrize("lam", [-40.0, -2.0, -0.3, -1e-3, -1e-8, 0.0, 1e-8, 1e-3, 0.3, 2.0, 40.0])
@pytest.mark.parametrize("radius", [1e-3, 0.5, 3.0, 12.0])
def test_closed_form_matches_quadrature(lam: float, radius: float) -> None:
    # |lam R| spans 0, 1e-11 ... 480, so series, closed-form and saturated branches are all covered.
    expected = _quad_entropy(lam, radius)
    assert spatial_entropy(lam, radius) == pytest.approx(expected, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("radius", [1e-3, 0.7, 1.0, 200.0, 1e6])
def test_uniform_disc(radius: float) -> None:
    assert spatial_entropy(0.0, radius) == pytest.approx(math.log(math.pi * radius**2), rel=1e-14, abs=1e-14)


def test_hand_worked_value() -> None:
    # lam = 1, R = 1, x = 1:
    #   int_0^1 rho e^-rho d rho = 1 - 2/e = 0.26424111765711533, so K = 1 / (2 pi * 0.264241...)
    #   -ln K = ln(1.6602759080158993) = 0.5069837982052907
    #   E[rho] = (2 - 5/e) / (1 - 2/e) = 0.16060279414278833 / 0.26424111765711533 = 0.6077888088226671
    #   SE = -ln K + lam E[rho] = 0.5069837982052907 + 0.6077888088226671 = 1.1147726070279578
    assert spatial_entropy(1.0, 1.0) == pytest.approx(1.1147726070279578, rel=1e-14)
    # Rescaling lengths by c shifts a 2-D differential entropy by 2 ln c: SE(lam/c, cR) = SE(lam, R) + 2 ln c.
    assert spatial_entropy(0.5, 2.0) == pytest.approx(1.1147726070279578 + 2 * math.log(2.0), rel=1e-14)


@pytest.mark.parametrize("radius", [0.01, 1.0, 50.0])
def test_continuous_at_zero_lambda(radius: float) -> None:
    base = math.log(math.pi * radius**2)
    # The uniform disc maximises entropy, so the first order vanishes:
    # SE = ln(pi R^2) - x^2 Var(rho/R)/2 + O(x^3), Var(rho/R) = 1/2 - (2/3)^2 = 1/18 under the uniform disc.
    for sign in (1.0, -1.0):
        x = sign * 1e-3
        assert (spatial_entropy(x / radius, radius) - base) / x**2 == pytest.approx(-1 / 36, rel=2e-3)
        for x_tiny in (1e-8, 1e-12, 1e-300):
            assert spatial_entropy(sign * x_tiny / radius, radius) == pytest.approx(base, rel=0, abs=1e-14)


@pytest.mark.parametrize("lam", [1.0, -1.0])
def test_continuous_across_series_switch(lam: float) -> None:
    # |lam R| = 1 is where the Taylor series hands over to the closed form.
    step = 1e-9
    below, at, above = spatial_entropy(lam, [1 - step, 1.0, 1 + step])
    assert below < at < above
    assert above - below == pytest.approx(2 * (at - below), rel=1e-4)


@pytest.mark.parametrize("lam", [-3.0, -0.01, 0.0, 0.01, 0.7, 5.0])
def test_strictly_increasing_in_radius(lam: float) -> None:
    radii = np.geomspace(1e-4, 30.0 / max(abs(lam), 1e-2), 3001)
    assert np.all(np.diff(spatial_entropy(lam, radii)) > 0)


@pytest.mark.parametrize("lam", [1e-4, 0.3, 8.0])
def test_limit_large_radius_positive_lambda(lam: float) -> None:
    sup = math.log(2 * math.pi / lam**2) + 2
    assert entropy_supremum(lam) == pytest.approx(sup, rel=1e-15)
    gaps = sup - spatial_entropy(lam, np.array([5.0, 10.0, 20.0, 40.0]) / lam)
    assert np.all(gaps > 0) and np.all(np.diff(gaps) < 0)
    assert gaps[-1] < 1e-14 * max(1.0, abs(sup)) + 1e-14
    assert spatial_entropy(lam, 1e4 / lam) == pytest.approx(sup, rel=1e-15)
    assert spatial_entropy(1e200, 1e200) == entropy_supremum(1e200)


@pytest.mark.parametrize("lam", [-1e-2, -1.0, -30.0])
def test_limit_large_radius_negative_lambda(lam: float) -> None:
    # Mass hugs the rim: SE = ln(2 pi R / |lam|) + 1 - 2 / |lam R| + O(|lam R|^-2).
    y = 1e6
    radius = y / abs(lam)
    asymptote = math.log(2 * math.pi * radius / abs(lam)) + 1
    assert (spatial_entropy(lam, radius) - asymptote) * y == pytest.approx(-2.0, rel=1e-3)
    assert entropy_supremum(lam) == math.inf
    assert spatial_entropy(-1e200, 1e200) == pytest.approx(math.log(2 * math.pi) + 1, rel=1e-14)


def test_vectorised_and_scalar_returns() -> None:
    lams = np.array([[-1.0], [0.0], [2.0]])
    radii = np.array([0.5, 1.0, 4.0, 9.0])
    grid = spatial_entropy(lams, radii)
    assert isinstance(grid, np.ndarray) and grid.shape == (3, 4)
    assert grid[2, 1] == spatial_entropy(2.0, 1.0)
    assert isinstance(spatial_entropy(2.0, 1.0), float)
    assert isinstance(entropy_distance(2.0, 0.1), float)
    back = entropy_distance(lams, grid)
    np.testing.assert_allclose(back, np.broadcast_to(radii, (3, 4)), rtol=1e-11)


@settings(max_examples=150, deadline=None)
@given(
    lam=st.one_of(st.just(0.0), st.floats(-5.0, 5.0, allow_nan=False)),
    radius=st.floats(1e-3, 1e3),
)
@example(lam=5e-324, radius=0.5)  # subnormal: the saturation radius 800 / lam is beyond the float range
@example(lam=-5e-324, radius=0.5)
def test_inverse_round_trip(lam: float, radius: float) -> None:
    entropy = spatial_entropy(lam, radius)
    if lam > 0 and entropy >= entropy_supremum(lam):
        return  # saturated in float64: R is not recoverable (and must raise; see below)
    d = entropy_distance(lam, entropy)
    assert spatial_entropy(lam, d) == pytest.approx(entropy, rel=1e-12, abs=1e-12)
    if lam * radius <= 20:  # beyond that SE is too flat in R for R to be well determined
        assert d == pytest.approx(radius, rel=1e-9)


def test_inverse_uniform_and_near_supremum() -> None:
    assert entropy_distance(0.0, 2.5) == pytest.approx(math.sqrt(math.exp(2.5) / math.pi), rel=1e-15)
    sup = entropy_supremum(0.5)
    d = entropy_distance(0.5, sup - 1e-9)
    assert 0.5 * d > 20 and math.isfinite(d)
    assert entropy_distance(-0.5, 40.0) > 0


@pytest.mark.parametrize("excess", [0.0, 1e-9, 1.0])
def test_entropy_at_or_above_supremum_raises(excess: float) -> None:
    sup = entropy_supremum(2.0)
    with pytest.raises(ValueError, match="supremum"):
        entropy_distance(2.0, sup + excess)
    with pytest.raises(ValueError, match="supremum"):
        entropy_distance([0.0, 2.0], [1.0, sup + excess])


@pytest.mark.parametrize("radius", [0.0, -1.0, math.nan, math.inf, -math.inf, [1.0, 0.0]])
def test_bad_radius_raises(radius: object) -> None:
    with pytest.raises(ValueError, match="radius"):
        spatial_entropy(1.0, radius)


@pytest.mark.parametrize("lam", [math.nan, math.inf, -math.inf, "abc"])
def test_bad_lambda_raises(lam: object) -> None:
    with pytest.raises(ValueError, match="lam"):
        spatial_entropy(lam, 1.0)
    with pytest.raises(ValueError, match="lam"):
        entropy_distance(lam, 1.0)


@pytest.mark.parametrize("entropy", [math.nan, math.inf, -math.inf])
def test_bad_entropy_raises(entropy: float) -> None:
    with pytest.raises(ValueError, match="entropy"):
        entropy_distance(0.5, entropy)


def test_a_radius_beyond_the_float_range_is_refused_in_one_line() -> None:
    # the last is below its supremum (1493 nats) but past the float range
    for lam, entropy in ((0.0, 5000.0), (-1e-300, 3000.0), (5e-324, 1450.0)):
        with pytest.raises(ValueError, match="beyond the float range"):
            entropy_distance(lam, entropy)

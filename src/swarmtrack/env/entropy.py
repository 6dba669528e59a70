"""Spatial entropy of an exponential density on a disc (Yue et al., Drones 2023, 7(3):150, eq. 12-16).

The density ``p(rho) = K exp(-lam * rho)`` lives on a 2-D disc of radius ``R``; ``rho`` is the distance
from the disc centre and the area element is ``2 pi rho d rho``. With ``x = lam * R``:

* ``int_0^R rho exp(-lam rho) d rho = (1 - e^-x (1 + x)) / lam^2``, so
  ``K = lam^2 / (2 pi (1 - e^-x (1 + x)))``;
* ``E[rho] = (2 - e^-x (x^2 + 2x + 2)) / (lam (1 - e^-x (1 + x)))``;
* ``SE(lam, R) = -int p ln p dA = -ln K + lam E[rho]``.

``lam = 0`` is the uniform disc, ``SE = ln(pi R^2)``, and the formulas are continuous there. Negative
``lam`` (density rising towards the rim) is supported; as ``R -> inf`` then
``SE ~ ln(2 pi R / |lam|) + 1``. For ``lam > 0``, ``SE`` increases towards its supremum
``ln(2 pi / lam^2) + 2``. For every ``lam``, ``SE`` is strictly increasing in ``R``, because
``dSE/dR = (2 pi R p(R)) (1 + lam (R - E[rho])) > 0``; :func:`entropy_distance` inverts it.

Units: ``radius`` (and the returned distance) in metres, ``lam`` in 1/metre, entropies in nats
(natural log). A differential entropy depends on the unit of length: it changes by ``2 ln c`` when
lengths are rescaled by ``c``.

Numerics: with ``g_n(x) = int_0^1 t^n e^(-x t) dt`` (so ``I_1 = R^2 g_1``, ``I_2 = R^3 g_2``) we have
``SE = ln(2 pi) + 2 ln R + ln g_1(x) + x g_2(x) / g_1(x)``. For ``|x| <= 1`` the ``g_n`` come from their
Taylor series; elsewhere closed forms rearranged so that nothing cancels or overflows, with
``ln|lam|`` and ``ln R`` kept apart so huge ``|lam| R`` is fine.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from ..errors import SwarmtrackError

__all__ = ["entropy_distance", "entropy_supremum", "spatial_entropy"]

ArrayLike = npt.ArrayLike

_LN_2PI = math.log(2.0 * math.pi)
_LN_PI = math.log(math.pi)
_SERIES_MAX = 1.0  # |x| at or below which the Taylor series is used
_SERIES_TERMS = 24  # 1/24! ~ 1.6e-24: enough for |x| <= 1
_X_CLIP = 800.0  # exp(-800) == 0.0 in float64: the e^-x terms vanish exactly beyond this
_U_MAX = math.log(sys.float_info.max)  # the largest ln R of a float radius


def _check_finite(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise SwarmtrackError(f"{name} must be finite (got {value!r})")


def _as_float_array(name: str, value: ArrayLike) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SwarmtrackError(f"{name} must be a real number or array of them (got {value!r})") from exc
    _check_finite(name, arr)
    return arr


def _check_radius(radius: np.ndarray) -> None:
    if not np.all(radius > 0):
        raise SwarmtrackError(f"radius must be > 0 (got {radius!r})")


def _series_terms(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(ln g_1(x), x g_2(x) / g_1(x))`` from the Taylor series; accurate for ``|x| <= 1``."""
    g1 = np.zeros_like(x)
    g2 = np.zeros_like(x)
    term = np.ones_like(x)  # (-x)^k / k!
    for k in range(_SERIES_TERMS):
        g1 += term / (k + 2)
        g2 += term / (k + 3)
        term = term * (-x) / (k + 1)
    return np.log(g1), x * g2 / g1


def _spatial_entropy_array(lam: np.ndarray, radius: np.ndarray) -> np.ndarray:
    lam, radius = np.broadcast_arrays(lam, radius)
    with np.errstate(over="ignore"):
        x = lam * radius  # may overflow to +-inf; only used where that is harmless
    out = np.empty(x.shape, dtype=float)
    ln_r = np.log(radius)

    small = np.abs(x) <= _SERIES_MAX
    if np.any(small):
        ln_g1, ratio = _series_terms(x[small])
        out[small] = _LN_2PI + 2.0 * ln_r[small] + ln_g1 + ratio

    pos = x > _SERIES_MAX
    if np.any(pos):
        # SE = ln(2 pi / lam^2) + ln(1 - a(1+x)) + (2 - a(x^2+2x+2)) / (1 - a(1+x)),  a = e^-x
        xc = np.minimum(x[pos], _X_CLIP)
        a = np.exp(-xc)
        d1 = 1.0 - a * (1.0 + xc)
        d2 = 2.0 - a * (xc * xc + 2.0 * xc + 2.0)
        out[pos] = _LN_2PI - 2.0 * np.log(lam[pos]) + np.log(d1) + d2 / d1

    neg = x < -_SERIES_MAX
    if np.any(neg):
        # y = -x > 1, a = e^-y, D = y - 1 + a:
        # SE = ln(2 pi R / |lam|) + ln(D / y) + 1 - (1 - (y+1) a) / D
        y = -x[neg]
        yc = np.minimum(y, _X_CLIP)
        a = np.exp(-yc)
        big_d = y - 1.0 + a
        out[neg] = (
            _LN_2PI
            + ln_r[neg]
            - np.log(-lam[neg])
            + np.log1p((a - 1.0) / y)
            + 1.0
            - (1.0 - (yc + 1.0) * a) / big_d
        )
    return out


def _scalar_or_array(arr: np.ndarray) -> float | np.ndarray:
    return float(arr) if arr.ndim == 0 else arr


def spatial_entropy(lam: ArrayLike, radius: ArrayLike) -> float | np.ndarray:
    """Spatial entropy SE (nats) of ``p(rho) = K exp(-lam rho)`` on a disc of ``radius`` metres.

    ``lam`` (1/m) may be any finite real, including 0 (uniform disc) and negative values; ``radius``
    must be finite and > 0. Broadcasts over arrays; returns a float for scalar inputs.
    """
    lam_a = _as_float_array("lam", lam)
    r_a = _as_float_array("radius", radius)
    _check_radius(r_a)
    return _scalar_or_array(_spatial_entropy_array(lam_a, r_a))


def entropy_supremum(lam: ArrayLike) -> float | np.ndarray:
    """``sup_R SE(lam, R)`` in nats: ``ln(2 pi / lam^2) + 2`` for ``lam > 0``, ``+inf`` otherwise."""
    lam_a = _as_float_array("lam", lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        sup = np.where(lam_a > 0, _LN_2PI - 2.0 * np.log(np.where(lam_a > 0, lam_a, 1.0)) + 2.0, np.inf)
    return _scalar_or_array(sup)


def _entropy_distance_scalar(lam: float, entropy: float) -> float:
    sup = float(entropy_supremum(lam))
    if entropy >= sup:
        raise SwarmtrackError(
            f"entropy {entropy!r} nats is not below the supremum ln(2 pi / lam^2) + 2 = {sup!r} nats "
            f"reachable with lam = {lam!r}; no finite radius gives it"
        )
    # Work in u = ln R. The uniform disc maximises entropy on a disc, so SE(lam, R) <= ln(pi R^2):
    # u0 = (entropy - ln pi) / 2 gives SE <= entropy and is a lower bracket (exact for lam == 0).
    u0 = 0.5 * (entropy - _LN_PI)
    if lam == 0.0:
        u_root = u0
    else:

        def f(u: float) -> float:
            return float(_spatial_entropy_array(np.asarray(lam), np.asarray(math.exp(u)))) - entropy

        if u0 > _U_MAX:
            raise _beyond_float_range(entropy)
        f_lo = f(u0)
        if f_lo >= 0.0:
            u_root = u0
        else:
            if lam > 0:
                # e^-x terms vanish for x >= 800, where the computed SE equals the supremum exactly; a
                # subnormal lam would put that radius beyond the float range, so the bracket stops there.
                u_hi = min(max(math.log(_X_CLIP) - math.log(lam), u0 + 1.0), _U_MAX)
            else:
                u_hi = min(u0 + 1.0, _U_MAX)
                while f(u_hi) <= 0.0 and u_hi < _U_MAX:  # SE grows like ln R, so this ends quickly
                    u_hi = min(u0 + 2.0 * (u_hi - u0), _U_MAX)
            if f(u_hi) < 0.0:
                raise _beyond_float_range(entropy)
            u_root = brentq(f, u0, u_hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    try:
        return math.exp(u_root)
    except OverflowError:
        raise _beyond_float_range(entropy) from None


def _beyond_float_range(entropy: float) -> SwarmtrackError:
    return SwarmtrackError(f"entropy {entropy!r} nats needs a radius beyond the float range")


def entropy_distance(lam: ArrayLike, entropy: ArrayLike) -> float | np.ndarray:
    """Radius ``d_SE`` (metres) with ``spatial_entropy(lam, d_SE) == entropy`` (nats).

    Uses that SE is strictly increasing in the radius and brackets the root in ``ln R`` for
    :func:`scipy.optimize.brentq`. For ``lam > 0`` the entropy must lie below
    :func:`entropy_supremum`, otherwise ``ValueError``. Broadcasts over arrays.
    """
    lam_a = _as_float_array("lam", lam)
    h_a = _as_float_array("entropy", entropy)
    lam_b, h_b = np.broadcast_arrays(lam_a, h_a)
    out = np.empty(lam_b.shape, dtype=float)
    for idx in np.ndindex(lam_b.shape):
        out[idx] = _entropy_distance_scalar(float(lam_b[idx]), float(h_b[idx]))
    return _scalar_or_array(out)

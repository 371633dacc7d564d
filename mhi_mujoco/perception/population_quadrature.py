"""The quadrature of the population model's marginal likelihood, and the psychometric
table on its nodes.

The fit maximises the marginal likelihood, each subject's t integrated out by the
trapezoid rule on a grid in standardized units z = (t − μ_c)/σ_c, ±6 sd (the normal's mass
beyond: 2e-9), in steps of 0.1 sd (121 nodes), finer where w/σ is small. A subject's
likelihood in t is sharp there (30 reports pin t to a fraction of w), and the trapezoid
rule on a smooth integrand errs by about exp(−2π²·(width/step)²). Measured against
nested adaptive quadrature (``scipy.integrate.quad``, relative tolerance 1e-10) for
single subjects of both conditions: w = 0.35, σ = 0.55, ρ = 0.8, λ = 0.05: 1e-14 nats at
0.1 sd, 1e-7 at 0.2 sd; w = 0.05, σ = 0.6: 7e-3 at 0.1 sd, 2e-5 at 0.07, 4e-9 at 0.05,
4e-14 at 0.02. So a subject's likelihood is about 0.6·w/σ wide in z, and the step is
min(0.1, 0.45·w/σ), at least 0.01 (``_z_step``; the fit refines the grid once it has
found w/σ). What remains is the truncation, measured at 1e-8 to 1e-7 nats (the tests).

``_psychometric`` tabulates, at every node, ln p and ln(1 − p) of the psychometric function
P(report | k, t) = floor + gain·Φ((ln k − t)/w) (``population``'s module docstring) and their
derivatives, for one matrix product with a subject's report counts (``_product``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.special

from mhi_mujoco.perception.population_params import _unpack, _Values

if TYPE_CHECKING:
    from mhi_mujoco.perception.population_reports import _Panel

_Z_HALF_RANGE = 6.0  # the quadrature grid's half-width [sd]: the tail beyond holds 2e-9
_Z_STEP = 0.1  # its step [sd] (see the module docstring) ...
_STEP_PER_WIDTH = 0.45  # ... or 0.45·w/σ where that is smaller ...
_Z_STEP_MIN = 0.01  # ... but not below: 1201 nodes, (G, G) arrays of 1.4e6 [sd]
_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


@functools.lru_cache(maxsize=8)
def _nodes(step: float) -> _Nodes:
    """The quadrature nodes on [−6, 6] sd for ``step`` [sd], computed once per step."""
    n = math.ceil(_Z_HALF_RANGE / step)
    z = np.linspace(-_Z_HALF_RANGE, _Z_HALF_RANGE, 2 * n + 1)
    weights = np.full(z.size, z[1] - z[0])
    weights[[0, -1]] /= 2  # trapezoid
    log_w = np.log(weights)
    nodes = _Nodes(
        z=z,
        log_prior=log_w - 0.5 * z * z - _LOG_SQRT_2PI,
        log_weights2=log_w[:, None] + log_w[None, :] - math.log(2 * math.pi),
        square=z[:, None] ** 2 + z[None, :] ** 2,
        product=z[:, None] * z[None, :],
    )
    for field in dataclasses.fields(nodes):
        getattr(nodes, field.name).flags.writeable = False  # shared through the cache
    return nodes


@dataclasses.dataclass(frozen=True)
class _Nodes:
    z: np.ndarray  # (G,) [sd]
    log_prior: np.ndarray  # (G,) ln(weight·φ(z))
    log_weights2: np.ndarray  # (G, G) ln(weight_i·weight_j / 2π)
    square: np.ndarray  # (G, G) z_1² + z_2²
    product: np.ndarray  # (G, G) z_1·z_2


def _z_step(panel: _Panel, theta: np.ndarray) -> float:
    """The quadrature step [sd] for the parameters ``theta``: ``_Z_STEP`` unless w/σ is so
    small that a subject's likelihood, about 0.6·w/σ wide in z (measured), would get fewer
    than 1.3 nodes across that width (the smallest w_c/σ_c over the conditions)."""
    v = _unpack(theta, panel.model)
    ratio = min(w / float(s) for w, s in zip(v.widths, v.sigma, strict=True))
    return max(_Z_STEP_MIN, min(_Z_STEP, _STEP_PER_WIDTH * ratio))


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The matrix product a·b in numpy's own loop, not BLAS: these products are small
    (10^5 to 10^6 multiplications), and a multithreaded BLAS's spinning workers slowed
    whole fits threefold or more on a shared two-core machine, where studies run many
    fits side by side."""
    return np.einsum("ij,jk->ik", a, b)


def _exp(a: np.ndarray) -> np.ndarray:
    """exp, with results below e^-600 flushed to 0: subnormal numbers make the products
    that follow a hundred times slower, and terms that small change no sum."""
    return np.exp(np.where(a < -600.0, -np.inf, a))


def _psychometric(x, t, width, v: _Values, lapse_model: str) -> np.ndarray:
    """ln p, ln(1 − p) and their derivatives at the nodes t, stacked for one product
    with a subject's [reports | silences] counts: (2K, B·G).

    Columns per node, in blocks of G: the log-likelihood of a report, then its
    derivatives in t, in ln w and in each lapse parameter (dp/p for a yes, −dp/(1 − p)
    for a no), B = 3 + the lapse parameters.
    """
    u = (x[None, :] - t[:, None]) / width  # (G, K)
    gain = v.gain
    cdf, sf = scipy.special.ndtr(u), scipy.special.ndtr(-u)
    p, q = v.floor + gain * cdf, v.ceiling_miss + gain * sf
    if min(p.min(), q.min()) > 1e-280:  # the usual case: plain floating point is exact enough
        log_p, log_q = np.log(p), np.log(q)
        inv_p, inv_q = 1 / p, 1 / q
        phi = np.exp(-0.5 * u * u) / math.sqrt(2 * math.pi)
        over_p, over_q = phi * inv_p, phi * inv_q
    else:  # far tails (no lapses, a narrow w): in logs, capped so that nothing is infinite
        log_p, log_q = scipy.special.log_ndtr(u), scipy.special.log_ndtr(-u)
        log_p = _plus_floor(log_p, v.floor, gain)
        log_q = _plus_floor(log_q, v.ceiling_miss, gain)
        log_phi = -0.5 * u * u - _LOG_SQRT_2PI
        # A report the parameters make all but impossible gets a huge derivative, never
        # an infinity (0·inf would be NaN in the product with the counts).
        inv_p, inv_q = (_exp(np.minimum(-a, 700.0)) for a in (log_p, log_q))
        over_p, over_q = (_exp(np.minimum(log_phi - a, 700.0)) for a in (log_p, log_q))
    if lapse_model == "symmetric":  # dp/dλ = 1/2 − Φ
        lapse_term = 0.5 - cdf
        lapse_yes, lapse_no = [lapse_term * inv_p], [-lapse_term * inv_q]
    elif lapse_model == "guess_and_lapse":  # dp/dγ = 1 − Φ, dp/dλ = −Φ
        lapse_yes, lapse_no = [sf * inv_p, -cdf * inv_p], [-sf * inv_q, cdf * inv_q]
    else:
        lapse_yes, lapse_no = [], []
    yes = np.concatenate([log_p, -gain / width * over_p, -gain * u * over_p, *lapse_yes])
    no = np.concatenate([log_q, gain / width * over_q, gain * u * over_q, *lapse_no])
    return np.concatenate([yes, no], axis=1).T  # (B·G, 2K) transposed


def _plus_floor(log_cdf: np.ndarray, floor: float, gain: float) -> np.ndarray:
    """ln(floor + gain·e^log_cdf), computed in logs."""
    if floor > 0:
        return np.logaddexp(math.log(floor), math.log(gain) + log_cdf)
    return log_cdf + math.log(gain) if gain != 1 else log_cdf

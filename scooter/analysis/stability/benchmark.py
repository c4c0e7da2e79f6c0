"""The benchmark bicycle's coefficient matrices from two linearisations (book section 9.2).

The published benchmark writes the linearised Whipple bicycle as
``M q'' + v C1 q' + (g K0 + v^2 K2) q = 0``; this recovers ``M, C1, K0, K2``
from the package's own linearisation, to compare entry by entry.
"""
from __future__ import annotations

from .linearisation import _equations, linearise
from .steady_running import _parameters

__all__ = ["benchmark_coefficients"]


def benchmark_coefficients(params=None, speed=5.0):
    """``M, C1, K0, K2`` of the benchmark bicycle from two linearisations (book section 9.2).

    ``C = v C1`` and ``K = g K0 + v^2 K2``: ``K0 = K(v = 0) / g``,
    ``K2 = (K(v) - K(0)) / v^2``, ``C1 = C(v) / v``; exact because ``K`` is
    quadratic and ``C`` linear in ``v``.
    """
    values, _ = _parameters("benchmark-bicycle", params)
    eqs = _equations("benchmark-bicycle", params, False)
    lin0 = linearise("benchmark-bicycle", 0.0, params, _equations_cache=eqs)
    linv = linearise("benchmark-bicycle", speed, params, _equations_cache=eqs)
    g = values["g"]
    return {"M": lin0.M, "C1": linv.C / speed, "K0": lin0.K / g,
            "K2": (linv.K - lin0.K) / speed**2}

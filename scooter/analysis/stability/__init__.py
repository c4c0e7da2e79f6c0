"""Linear stability of steady straight running: eigenvalues versus speed (book chapter 9).

The method, for a model with holonomic constraints ``C(q) = 0`` and
nonholonomic constraints ``B(q) qd = 0``:

1. *Coordinate partitioning.* Split ``q`` into independent ``q_i`` and
   dependent ``q_d`` (``C(q_i, q_d) = 0`` gives ``q_d``, Newton's method), and the
   speeds into independent ``u`` and the rest (``D qd = 0`` gives them:
   ``D_d qd_d = -D_i u``). The reduced state is ``x = (q_i, u)`` and

   .. math:: \\dot x = f(x) = (\\dot q_i,\\; \\ddot q[u]),

   with ``qdd`` from the augmented system ``[[M, D^T], [D, 0]] (qdd, lambda) =
   (Q + Qv, -Ddot qd - Edot)`` (no Baumgarte terms: the state is on the
   constraint manifold by construction).
2. *Reference.* Upright, straight, at speed ``v``; free in-plane coordinates
   (the suspensions) at static equilibrium, found by Newton's method on their
   accelerations.
3. *Exact differentiation.* The state matrix ``A = df/dx`` by the complex
   step, ``A e_k = Im f(x0 + i h e_k) / h`` with ``h = 1e-30``: no subtraction,
   so no cancellation error; the numpy functions of the derived model are
   evaluated in complex arithmetic (this needs analytic expressions: no ``abs``
   or ``sign``, which :class:`ComplexFunctions` checks).
4. *Ignorable coordinates.* Position on the ground, heading, wheel angles and
   the forward speed do not feed back (their columns of ``A`` vanish in the other
   rows, which is checked); dropping them leaves the state matrix whose
   eigenvalues decide stability.
5. *Modes.* Each root is named from its eigenvector at that speed alone: the
   lateral ones weave (oscillatory), castering (the most steer-dominated real
   root) or capsize (the other real roots), the in-plane ones of the scooter's
   suspensions bounce and pitch; see :func:`name_lateral` and
   :func:`name_in_plane`. A sweep follows each root by continuity
   (:func:`track`) and names it at every speed by the same rules.
6. *Check.* :func:`settling_fit` and :func:`perturbation_run` fit the roots of
   the full nonlinear model (:func:`matrix_pencil`) to compare.

With the kept coordinates ``y`` and ``M_r = S^T M S`` (``S = dqd/du``), the
second-order form ``M_r y'' + C y' + K y = 0`` has ``C = -M_r A_uu`` and
``K = -M_r A_uq``; for the benchmark bicycle ``C = v C1`` and ``K = g K0 + v^2 K2``.

The modules, one idea each: :mod:`.complex_step` (the model in complex
arithmetic), :mod:`.steady_running` (the reference motion of each model),
:mod:`.reduced` (the reduced equations), :mod:`.linearisation` (the state
matrix and the second-order form), :mod:`.modes` (naming the roots),
:mod:`.benchmark` (the benchmark's coefficient matrices), :mod:`.tracking`
(roots versus speed), :mod:`.pencil` and :mod:`.nonlinear` (the nonlinear
check). The figures are in :mod:`scooter.faces.stability_plots`, the command
``python -m scooter stability`` in :mod:`scooter.faces.stability_cli`.

>>> lin = linearise("benchmark-bicycle", 5.0, progress=False)
>>> lin.state_names
('phi', 'delta', 'phi_d', 'delta_d')
>>> bool(max(lin.eigenvalues.real) < 0)
True
"""
from __future__ import annotations

from .benchmark import benchmark_coefficients
from .complex_step import H_STEP, ComplexFunctions, complex_functions
from .linearisation import Linearisation, linearise
from .modes import LATERAL_COLUMNS, STEER_DOMINANCE, name_in_plane, name_lateral
from .nonlinear import PerturbationRun, SettlingFit, perturbation_run, settling_fit
from .pencil import matrix_pencil
from .reduced import ReducedEquations
from .steady_running import MODEL_NAMES, STEADY_RUNNING, SteadyRunning, get_model
from .tracking import StabilityResult, critical_speeds, eigenvalues_vs_speed, parse_speeds, track

__all__ = ["ComplexFunctions", "complex_functions", "H_STEP", "SteadyRunning", "ReducedEquations",
           "Linearisation", "StabilityResult", "STEADY_RUNNING", "MODEL_NAMES", "get_model",
           "linearise", "eigenvalues_vs_speed", "benchmark_coefficients", "name_lateral",
           "name_in_plane", "LATERAL_COLUMNS", "STEER_DOMINANCE", "critical_speeds", "track",
           "parse_speeds", "perturbation_run", "PerturbationRun", "matrix_pencil", "settling_fit",
           "SettlingFit"]

"""The fast backend: generated straight-line code and numba kernels (book section 10.3).

What the readable backend (:mod:`~scooter.backends.lambdify_backend`) does with
numpy calls, this one does in a single compiled module, in three layers:

1. **Generated pieces** (:mod:`scooter.backends.codegen`): ``eval_dynamics`` writes the
   non-zero entries of the body-level stacks ``L, l qd, Mhat, Qhat, Qhat_v`` and
   the constraint terms ``C, D, E, Ddot qd, Edot``; ``eval_outputs`` writes the
   CG positions, rotations, named points and potential energy. Common
   subexpressions are shared across all pieces.
2. **Numerical assembly** (the kernels below, compiled with ``numba.njit``):
   ``M = L^T Mhat L`` and ``Q + Qv = L^T (Qhat + Qhat_v - Mhat l qd)`` summed over
   the non-zeros only, the augmented matrix ``[[M, D^T], [D, 0]]`` with the
   Baumgarte right-hand side, and a dense LU solve with partial pivoting.
3. **A compiled integrator**: Dormand-Prince 5(4) with exactly the step-size
   control, initial step and dense output of ``scipy.integrate.RK45``, and the
   fall events of :func:`scooter.backends.integration.integrate_scipy`, so that a whole run
   stays in machine code. ``simulate(..., integrator="scipy")`` still steps
   ``scipy.integrate.RK45`` with this backend's right-hand side.

The kernels are ordinary Python functions (listed in :data:`KERNELS`); their
source is copied, with the generated pieces, into one module file in the cache
folder (:func:`scooter.toolkit.cache.cache_dir`), keyed by the model's content, the
generator, the kernels' text and the numba version. numba's ``cache=True``
then keeps the compiled machine code beside it, so a second process loads
everything in well under a second. A module file whose checksum does not
match is regenerated; compiled code that fails to load is recompiled.

Thread safety: every thread gets its own scratch buffer (made on its first
call) and every compiled run its own, so one instance may be shared by threads.
"""
from __future__ import annotations

import ast
import errno
import hashlib
import importlib.util
import inspect
import json
import math
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..toolkit import cache
from . import native as _native
from .codegen import GENERATOR_VERSION, pieces_source
from .codegen import math_imports as codegen_math_imports
from .base import Backend

__all__ = ["NumbaBackend", "KERNELS", "generated_module_path", "ensure_module_file", "module_key"]

# ----------------------------------------------------------------------------------------
# Kernels. These plain functions are copied into the generated module (which defines
# N, MH, M, NB6, L_ROWPTR, L_COLS, MHAT_I, MHAT_J, eval_dynamics, eval_outputs, ...)
# and compiled there with numba.njit(cache=True). They are never called from here.
# ----------------------------------------------------------------------------------------
# ruff: noqa: F821


def buffer_size():
    """Length of the flat scratch buffer that :func:`workspace` cuts into arrays."""
    n2 = N + M
    return NB6 * N + 4 * NB6 + NB6 * NB6 + MH + M * N + 3 * M + N * N + N + n2 * n2 + 2 * n2


def workspace(buf):
    """Views of ``buf``: ``(L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b)``.

    ``r`` holds ``Qhat + Qhat_v - Mhat l qd``; ``Mq, f`` the reduced ``M`` and
    ``Q + Qv``; ``A, b`` the augmented system (after a solve: the solution
    ``[qdd; lambda]`` in ``b``; ``A`` is only filled, and factored, when the
    sparse solve refuses its pivots). The last ``N + M`` entries of ``buf`` are
    scratch for the dense solve. Entries outside the sparsity patterns are
    never written, so a buffer zeroed once stays valid.
    """
    o = 0
    L = buf[o:o + NB6 * N].reshape((NB6, N))
    o += NB6 * N
    lqd = buf[o:o + NB6]
    o += NB6
    Qhat = buf[o:o + NB6]
    o += NB6
    Mhat = buf[o:o + NB6 * NB6].reshape((NB6, NB6))
    o += NB6 * NB6
    Qhat_v = buf[o:o + NB6]
    o += NB6
    r = buf[o:o + NB6]
    o += NB6
    C = buf[o:o + MH]
    o += MH
    D = buf[o:o + M * N].reshape((M, N))
    o += M * N
    E = buf[o:o + M]
    o += M
    Ddot_qd = buf[o:o + M]
    o += M
    Edot = buf[o:o + M]
    o += M
    Mq = buf[o:o + N * N].reshape((N, N))
    o += N * N
    f = buf[o:o + N]
    o += N
    n2 = N + M
    A = buf[o:o + n2 * n2].reshape((n2, n2))
    o += n2 * n2
    b = buf[o:o + n2]
    return (L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b)


def assemble_mass_and_forces(ws):
    """``M = L^T Mhat L`` and ``f = L^T (Qhat + Qhat_v - Mhat l qd)`` over the non-zeros.

    For each non-zero ``Mhat[i, j]`` the outer product of the non-zeros of rows
    ``i`` and ``j`` of ``L`` is added to ``M`` (book section 3.3, assembled as the
    thesis' integration file does rather than expanded symbolically). Writing
    these sums out term by term saves about 0.4 us per call but costs about
    25 s more compilation, so the loops stay.
    """
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    for k in range(NB6):
        r[k] = Qhat[k] + Qhat_v[k]
    for a in range(N):
        f[a] = 0.0
        for c in range(N):
            Mq[a, c] = 0.0
    for e in range(MHAT_I.size):
        i = MHAT_I[e]
        j = MHAT_J[e]
        mij = Mhat[i, j]
        r[i] -= mij * lqd[j]
        for ka in range(L_ROWPTR[i], L_ROWPTR[i + 1]):
            a = L_COLS[ka]
            lia = mij * L[i, a]
            for kc in range(L_ROWPTR[j], L_ROWPTR[j + 1]):
                c = L_COLS[kc]
                Mq[a, c] += lia * L[j, c]
    for k in range(NB6):
        rk = r[k]
        for ka in range(L_ROWPTR[k], L_ROWPTR[k + 1]):
            a = L_COLS[ka]
            f[a] += L[k, a] * rk


def augmented_system(qd, alpha, beta, ws):
    """Fill ``A = [[M, D^T], [D, 0]]`` and ``b = [f; gamma]`` (book section 5.3).

    ``gamma = -Ddot qd - Edot - 2 alpha (D qd + E) - beta^2 [C; 0]``.
    """
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    for i in range(N):
        for j in range(N):
            A[i, j] = Mq[i, j]
        for j in range(M):
            A[i, N + j] = D[j, i]
            A[N + j, i] = D[j, i]
        b[i] = f[i]
    for i in range(M):
        for j in range(M):
            A[N + i, N + j] = 0.0
        v = E[i]
        for j in range(N):
            v += D[i, j] * qd[j]
        g = -Ddot_qd[i] - Edot[i] - 2.0 * alpha * v
        if i < MH:
            g -= beta * beta * C[i]
        b[N + i] = g


def rhs_vector(qd, alpha, beta, ws):
    """Only ``b = [f; gamma]`` of :func:`augmented_system` (the sparse solve reads ``Mq, D``)."""
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    for i in range(N):
        b[i] = f[i]
    for i in range(M):
        v = E[i]
        for j in range(N):
            v += D[i, j] * qd[j]
        g = -Ddot_qd[i] - Edot[i] - 2.0 * alpha * v
        if i < MH:
            g -= beta * beta * C[i]
        b[N + i] = g


def solve_augmented(qd, alpha, beta, ws, row):
    """``[qdd; lambda]`` into ``b``: the generated sparse LU, else dense LU; False if singular.

    ``sparse_solve`` (static pivot order, see :func:`scooter.backends.codegen.pivot_order`)
    refuses a pivot that is zero or small against its column; then ``A`` is
    filled and solved with partial pivoting, which also decides singularity.
    """
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    rhs_vector(qd, alpha, beta, ws)
    if sparse_solve(Mq, D, b):
        return True
    augmented_system(qd, alpha, beta, ws)
    return lu_solve(A, b, row)


def lu_solve(A, b, row):
    """Solve ``A x = b`` in place (``b`` becomes ``x``) by LU with partial pivoting.

    ``A`` is ``(N + M) x (N + M)``; ``row`` is scratch of that length (the pivot
    row is copied there, which lets the compiler vectorise the update). Returns
    False when a pivot is exactly zero (a singular matrix), as LAPACK's
    ``dgesv`` does.
    """
    n = N + M
    for k in range(n):
        piv = k
        amax = abs(A[k, k])
        for i in range(k + 1, n):
            v = abs(A[i, k])
            if v > amax:
                amax = v
                piv = i
        if amax == 0.0:
            return False
        if piv != k:
            for j in range(k, n):
                tmp = A[k, j]
                A[k, j] = A[piv, j]
                A[piv, j] = tmp
            tmp = b[k]
            b[k] = b[piv]
            b[piv] = tmp
        inv = 1.0 / A[k, k]
        for j in range(k + 1, n):
            row[j] = A[k, j]
        bk = b[k]
        for i in range(k + 1, n):
            lik = A[i, k] * inv
            if lik != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= lik * row[j]
                b[i] -= lik * bk
    for k in range(n - 1, -1, -1):
        s = b[k]
        for j in range(k + 1, n):
            s -= A[k, j] * b[j]
        b[k] = s / A[k, k]
    return True


def accelerations_into(t, q, qd, p, u, alpha, beta, buf, row, qdd, lam):
    """``qdd`` (N) and ``lam`` (M) from the augmented system.

    Returns 0 on success, 1 for a singular matrix, 2 for non-finite results.
    """
    ws = workspace(buf)
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    eval_dynamics(t, q, qd, p, u, L, lqd, Mhat, Qhat, Qhat_v, C, D, E, Ddot_qd, Edot)
    assemble_mass_and_forces(ws)
    if not solve_augmented(qd, alpha, beta, ws, row):
        return 1
    status = 0
    for i in range(N):
        qdd[i] = b[i]
        if not math.isfinite(b[i]):
            status = 2
    for i in range(M):
        lam[i] = b[N + i]
        if not math.isfinite(b[N + i]):
            status = 2
    return status


def evaluate(t, y, p, u, alpha, beta, buf, level, dy):
    """Fill the workspace in ``buf`` up to ``level`` at the state ``y = [q; qd]`` (entry point).

    Level 0: the body-level pieces (``C, D, E, Ddot qd, Edot``, ...); 1: also
    ``M`` and ``Q + Qv``; 2: also the augmented solve, leaving ``[qdd; lambda]``
    in ``b`` and ``dy = [qd; qdd]``. Returns 0 on success, 1 for a singular
    matrix, 2 for non-finite results.
    """
    q = y[:N]
    qd = y[N:]
    ws = workspace(buf)
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = ws
    eval_dynamics(t, q, qd, p, u, L, lqd, Mhat, Qhat, Qhat_v, C, D, E, Ddot_qd, Edot)
    if level >= 1:
        assemble_mass_and_forces(ws)
    if level >= 2:
        if not solve_augmented(qd, alpha, beta, ws, buf[buf.size - (N + M):]):
            return 1
        for i in range(N):
            dy[i] = qd[i]
            dy[N + i] = b[i]
        for i in range(N + M):
            if not math.isfinite(b[i]):
                return 2
    return 0


def outputs(q, p, positions, rotations, points, potential):
    """CG positions, rotations, named points and potential energy at ``(q, p)`` (entry point)."""
    eval_outputs(q, p, positions, rotations, points, potential)


def scenario_inputs(t, spec, u):
    """The input vector at ``t`` from ``spec = [K, i_tau, i_f, A, w]``.

    ``u[i_tau] = K t`` (a torque ramp) when ``i_tau >= 0``; when ``i_f >= 0`` the prescribed motion
    ``A sin(w t)`` and its two derivatives go to ``u[i_f], u[i_f + 1], u[i_f + 2]``.
    """
    for i in range(u.size):
        u[i] = 0.0
    i_tau = int(spec[1])
    if i_tau >= 0:
        u[i_tau] = spec[0] * t
    i_f = int(spec[2])
    if i_f >= 0:
        amp = spec[3]
        w = spec[4]
        s = math.sin(w * t)
        u[i_f] = amp * s
        u[i_f + 1] = amp * w * math.cos(w * t)
        u[i_f + 2] = -amp * w * w * s


def controlled_inputs(t, y, spec, u):
    """The scenario's inputs plus a compiled controller's steer torque (book section 11.5).

    ``spec[:5]`` is the scenario (:func:`scenario_inputs`). A longer ``spec``
    continues with the block of :meth:`scooter.analysis.control.StateFeedback.compiled`:
    ``n_x, n_v, i_T, T_max, i_xd, i_yd, i_psi, t0, t_s, ff0, ff1``, then the state
    indices, ``a, b, c`` (n_x each), the table's speeds (n_v) and gains (n_v x n_x,
    by rows): ``u[i_T] += sat(ff0 + ff1 s - sum_k K_k(v) (y[i_k] - r_k(t)), T_max)``.
    """
    scenario_inputs(t, spec, u)
    if spec.size <= 5:
        return
    o = 5
    nx = int(spec[o])
    nv = int(spec[o + 1])
    i_t = int(spec[o + 2])
    t_max = spec[o + 3]
    psi = y[int(spec[o + 6])]
    v = y[int(spec[o + 4])] * math.cos(psi) + y[int(spec[o + 5])] * math.sin(psi)
    x = (t - spec[o + 7]) / spec[o + 8]
    if x <= 0.0:
        s = 0.0
    elif x >= 1.0:
        s = 1.0
    else:
        s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    o_i = o + 11
    o_a = o_i + nx
    o_b = o_a + nx
    o_c = o_b + nx
    o_v = o_c + nx
    o_g = o_v + nv
    j = 0
    w = 0.0
    if nv > 1:
        if v <= spec[o_v]:
            w = 0.0
        elif v >= spec[o_v + nv - 1]:
            j = nv - 2
            w = 1.0
        else:
            while j < nv - 2 and spec[o_v + j + 1] <= v:
                j += 1
            w = (v - spec[o_v + j]) / (spec[o_v + j + 1] - spec[o_v + j])
    torque = spec[o + 9] + spec[o + 10] * s
    for k in range(nx):
        g = spec[o_g + j * nx + k]
        if nv > 1:
            g = g + w * (spec[o_g + (j + 1) * nx + k] - g)
        r = spec[o_a + k] + spec[o_b + k] * t + spec[o_c + k] * s
        torque -= g * (y[int(spec[o_i + k])] - r)
    u[i_t] += min(max(torque, -t_max), t_max)


def inputs_at(t, y, spec, u):
    """:func:`controlled_inputs` as an entry point, to check the kernel from Python."""
    controlled_inputs(t, y, spec, u)


def state_derivative(t, y, p, spec, alpha, beta, buf, row, u, dy, lam):
    """``dy = [qd; qdd]`` at ``(t, y)`` with the scenario's (and controller's) inputs."""
    controlled_inputs(t, y, spec, u)
    status = accelerations_into(t, y[:N], y[N:], p, u, alpha, beta, buf, row, dy[N:], lam)
    for i in range(N):
        dy[i] = y[N + i]
    return status


def rms_norm_scaled(x, scale):
    """``sqrt(mean((x / scale)^2))``, scipy's error norm."""
    s = 0.0
    for i in range(x.size):
        v = x[i] / scale[i]
        s += v * v
    return math.sqrt(s / x.size)


def fall_events(y, lam, max_roll, tol, fall, g):
    """Positive while upright and loaded: roll margin and the two normal forces.

    ``fall = [i_roll, i_a, s_a, i_b, s_b]`` (:meth:`FallCriteria.kernel_array`):
    ``g = [max_roll - |y[i_roll]|, s_a lam[i_a] + tol, s_b lam[i_b] + tol]``; an
    index -1 switches its event off (``g = 1``).
    """
    i = int(fall[0])
    g[0] = max_roll - abs(y[i]) if i >= 0 else 1.0
    for k in range(2):
        j = int(fall[1 + 2 * k])
        g[1 + k] = fall[2 + 2 * k] * lam[j] + tol if j >= 0 else 1.0


def dense_eval(t, t_old, h, y_old, Q, out):
    """scipy's ``RkDenseOutput``: ``y_old + h Q [x, x^2, x^3, x^4]``, ``x = (t - t_old)/h``."""
    x = (t - t_old) / h
    x2 = x * x
    x3 = x2 * x
    x4 = x3 * x
    for i in range(y_old.size):
        out[i] = y_old[i] + h * (Q[i, 0] * x + Q[i, 1] * x2 + Q[i, 2] * x3 + Q[i, 3] * x4)


def dopri5(mode, t_stop, t_end, y, f, lam, fstate, istate, p, spec, alpha, beta, rtol, atol,
           max_roll, tol, fall, t_grid, out_t, out_y, g_prev, RK_A, RK_B, RK_C, RK_E, RK_P,
           buf):
    """Dormand-Prince 5(4) with the control of ``scipy.integrate.RK45`` (entry point).

    ``mode = 0`` starts: ``f = f(0, y)``, ``lam`` and scipy's initial step
    (``select_initial_step``, order 4) into ``fstate[1]``; two right-hand sides.
    ``mode = 1`` steps from ``fstate[0]`` until ``t >= t_stop`` (steps are only
    clipped at ``t_end``, so chunks do not change the steps). Error norm: RMS of
    ``err / (atol + rtol max(|y|, |y_new|))``; safety 0.9, factors in [0.2, 10],
    exponent -1/5. After each accepted step the fall events are checked; a sign
    change is located by bisection on the dense output to 1e-10 s; the output
    grid points passed are written to ``out_t, out_y`` with the 4th-order
    interpolant.

    Carried between calls: ``y, f`` (FSAL derivative), ``lam``, ``g_prev``,
    ``fstate = [t, h_abs, t_fall, max_steps, h_min]``, ``istate = [k_next, n_out,
    n_steps, n_rhs, event]``. The guards: at most ``max_steps`` accepted steps in
    all, and no step shorter than ``h_min`` (s) except the last one, clipped at
    ``t_end``. Returns 0 (done), 1 (a fall event, index in ``istate[4]``, time in
    ``fstate[2]``), 2 (singular matrix), 3 (non-finite accelerations), 4 (step
    size below the spacing of doubles), 5 (step budget used up), 6 (step size
    below ``h_min``); on 2-6 ``fstate[2]`` is the time of the last accepted step.
    """
    n2 = y.size
    n_stages = RK_B.size
    row = np.empty(N + M)
    u = np.empty(NU)
    lam_tmp = np.empty(M)
    y_tmp = np.empty(n2)
    if mode == 0:
        status = state_derivative(0.0, y, p, spec, alpha, beta, buf, row, u, f, lam)
        istate[3] += 1
        if status != 0:
            return 1 + status
        scale = np.empty(n2)
        for i in range(n2):
            scale[i] = atol + abs(y[i]) * rtol
        d0 = rms_norm_scaled(y, scale)
        d1 = rms_norm_scaled(f, scale)
        if d0 < 1e-5 or d1 < 1e-5:
            h0 = 1e-6
        else:
            h0 = 0.01 * d0 / d1
        h0 = min(h0, t_end)
        for i in range(n2):
            y_tmp[i] = y[i] + h0 * f[i]
        f1 = np.empty(n2)
        status = state_derivative(h0, y_tmp, p, spec, alpha, beta, buf, row, u, f1, lam_tmp)
        istate[3] += 1
        if status != 0:
            return 1 + status
        for i in range(n2):
            f1[i] -= f[i]
        d2 = rms_norm_scaled(f1, scale) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
        fstate[1] = min(100.0 * h0, h1, t_end)
        return 0
    K = np.empty((n_stages + 1, n2))
    y_new = np.empty(n2)
    lam_new = np.empty(M)
    qdd_tmp = np.empty(N)
    g_new = np.empty(3)
    Q = np.empty((n2, RK_P.shape[1]))
    t = fstate[0]
    h_abs = fstate[1]
    max_steps = fstate[3]
    h_min = fstate[4]
    while t < t_stop and t < t_end:
        if istate[2] >= max_steps:
            fstate[2] = t
            return 5
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                fstate[2] = t
                return 4
            if h_abs < h_min and t + h_abs < t_end:
                fstate[2] = t
                return 6
            t_new = t + h_abs
            if t_new > t_end:
                t_new = t_end
            h = t_new - t
            h_abs = abs(h)
            for i in range(n2):
                K[0, i] = f[i]
            for s in range(1, n_stages):
                for i in range(n2):
                    acc = 0.0
                    for j in range(s):
                        acc += K[j, i] * RK_A[s, j]
                    y_tmp[i] = y[i] + acc * h
                status = state_derivative(t + RK_C[s] * h, y_tmp, p, spec, alpha, beta, buf, row,
                                          u, K[s], lam_tmp)
                istate[3] += 1
                if status != 0:
                    fstate[2] = t
                    return 1 + status
            for i in range(n2):
                acc = 0.0
                for j in range(n_stages):
                    acc += K[j, i] * RK_B[j]
                y_new[i] = y[i] + h * acc
            status = state_derivative(t + h, y_new, p, spec, alpha, beta, buf, row, u,
                                      K[n_stages], lam_new)
            istate[3] += 1
            if status != 0:
                fstate[2] = t
                return 1 + status
            s2 = 0.0
            for i in range(n2):
                acc = 0.0
                for j in range(n_stages + 1):
                    acc += K[j, i] * RK_E[j]
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                v = acc * h / sc
                s2 += v * v
            error_norm = math.sqrt(s2 / n2)
            if error_norm < 1.0:
                if error_norm == 0.0:
                    factor = 10.0
                else:
                    factor = min(10.0, 0.9 * error_norm ** -0.2)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(0.2, 0.9 * error_norm ** -0.2)
                rejected = True
        istate[2] += 1
        # Dense output: Q = K^T P.
        for i in range(n2):
            for c in range(RK_P.shape[1]):
                acc = 0.0
                for j in range(n_stages + 1):
                    acc += K[j, i] * RK_P[j, c]
                Q[i, c] = acc
        fall_events(y_new, lam_new, max_roll, tol, fall, g_new)
        t_stop_here = t_new
        event = -1
        for e in range(3):
            if g_prev[e] > 0.0 and g_new[e] <= 0.0:
                # Bisection on the interpolant (scipy's path uses brentq, xtol 1e-10).
                lo = t
                hi = t_new
                root = t_new
                ok = True
                while ok and hi - lo > 1e-10:
                    mid = 0.5 * (lo + hi)
                    dense_eval(mid, t, h, y, Q, y_tmp)
                    controlled_inputs(mid, y_tmp, spec, u)
                    accelerations_into(mid, y_tmp[:N], y_tmp[N:], p, u, alpha, beta, buf, row,
                                       qdd_tmp, lam_tmp)
                    fall_events(y_tmp, lam_tmp, max_roll, tol, fall, g_new)
                    if g_new[e] > 0.0:
                        lo = mid
                    else:
                        hi = mid
                    if not math.isfinite(g_new[e]):
                        ok = False
                if ok:
                    root = 0.5 * (lo + hi)
                fall_events(y_new, lam_new, max_roll, tol, fall, g_new)
                if event < 0 or root < t_stop_here:
                    t_stop_here = root
                    event = e
        k = istate[0]
        n_out = istate[1]
        while k < t_grid.size and t_grid[k] <= t_stop_here + 1e-12:
            out_t[n_out] = t_grid[k]
            dense_eval(t_grid[k], t, h, y, Q, out_y[n_out])
            k += 1
            n_out += 1
        if event >= 0 and out_t[n_out - 1] < t_stop_here:
            out_t[n_out] = t_stop_here
            dense_eval(t_stop_here, t, h, y, Q, out_y[n_out])
            n_out += 1
        istate[0] = k
        istate[1] = n_out
        for i in range(n2):
            y[i] = y_new[i]
            f[i] = K[n_stages, i]
        for i in range(M):
            lam[i] = lam_new[i]
        for e in range(3):
            g_prev[e] = g_new[e]
        t = t_new
        fstate[0] = t
        fstate[1] = h_abs
        if event >= 0:
            fstate[2] = t_stop_here
            istate[4] = event
            return 1
    return 0


#: The kernels copied into the generated module, with how each is compiled:
#: ``entry`` points are called from Python (and cached); ``helper`` and
#: ``internal`` functions are compiled once, without a Python wrapper, and
#: called. Helpers are small: LLVM inlines them into their callers when the
#: final module is optimised. (numba's own ``inline="always"`` copies and
#: re-types a helper's IR at every call site: that made ``dopri5`` take as long
#: to compile as ``evaluate``, a third of the cold start; book chapter 10,
#: *The benchmark*.) Every compiled function that calls the large generated
#: ``eval_dynamics`` links it, so only ``evaluate`` and ``accelerations_into`` call it.
KERNELS = ((buffer_size, "entry"), (workspace, "entry"), (assemble_mass_and_forces, "helper"),
           (augmented_system, "helper"), (rhs_vector, "helper"), (lu_solve, "helper"),
           (solve_augmented, "helper"), (accelerations_into, "internal"),
           (evaluate, "entry"), (outputs, "entry"), (scenario_inputs, "helper"),
           (controlled_inputs, "helper"), (inputs_at, "entry"), (state_derivative, "helper"),
           (rms_norm_scaled, "helper"), (fall_events, "helper"),
           (dense_eval, "helper"), (dopri5, "entry"))


# ----------------------------------------------------------------------------------------
# Writing, checking and loading the generated module.
# ----------------------------------------------------------------------------------------
_DECORATORS = {
    "entry": '@njit(cache=True, error_model="numpy")',
    "helper": '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)',
    "internal": '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)',
    "generated": '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)',
}
_CHECK_PREFIX = "# sha256 of the text above: "
MODULE_PREFIX = "scooter_numba_"


def _kernel_source():
    """The kernels' text, each with its decorator."""
    return "\n\n".join(_DECORATORS[role] + "\n" + inspect.getsource(k) for k, role in KERNELS)


def _numba_version():
    import numba
    return numba.__version__


def native_requested(native=None) -> bool:
    """Whether the generated pieces go straight to LLVM (:mod:`~scooter.backends.native`).

    ``native`` if given; else on, unless the environment sets ``SCOOTER_NATIVE=0``
    (then numba compiles the pieces, as it compiles the kernels).
    """
    if native is not None:
        return bool(native)
    return os.environ.get("SCOOTER_NATIVE", "1").strip().lower() not in ("0", "no", "false", "off")


def module_key(model, native=None) -> str:
    """Content key of the generated module: model, generator, kernels, numba, Python, mode."""
    pieces = (("native", _native.NATIVE_VERSION, inspect.getsource(_native))
              if native_requested(native) else ("numba-pieces",))
    return cache.content_key("numba-backend", model.key, GENERATOR_VERSION, _kernel_source(),
                             _numba_version(), sys.version_info[:2], np.__version__, *pieces)


def generated_module_path(model, native=None) -> Path:
    """Where the generated module of ``model`` lives (in the cache folder)."""
    key = module_key(model, native)
    return cache.cache_dir() / f"numba-{key[:24]}" / f"{MODULE_PREFIX}{key[:24]}.py"


#: The generated functions that :mod:`~scooter.backends.native` compiles straight to LLVM.
NATIVE_PIECES = ("eval_dynamics", "eval_outputs", "sparse_solve")
_TEXT_PREFIX = "_text_"


def piece_shapes(sizes) -> dict:
    """Shapes of the array arguments of the generated pieces, from the module's sizes."""
    N, MH, M, NB6 = sizes["N"], sizes["MH"], sizes["M"], sizes["NB6"]
    K, NPT, NP, NU = sizes["NBODIES"], sizes["NPOINTS"], sizes["NP"], sizes["NU"]
    return dict(q=(N,), qd=(N,), p=(NP,), u=(NU,), L=(NB6, N), lqd=(NB6,), Mhat=(NB6, NB6),
                Qhat=(NB6,), Qhat_v=(NB6,), C=(MH,), D=(M, N), E=(M,), Ddot_qd=(M,),
                Edot=(M,), positions=(K, 3), rotations=(K, 3, 3), points=(NPT, 3),
                potential=(1,), Mq=(N, N), b=(N + M,))


def _sizes(tree) -> dict:
    """The integer constants (``N = 17``) at the top level of a parsed text."""
    return {node.targets[0].id: node.value.value for node in tree.body
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
            and isinstance(node.value, ast.Constant) and type(node.value.value) is int}


def native_symbol(key, name) -> str:
    """The symbol under which the native code of piece ``name`` is published."""
    return f"scooter_{key[:24]}_{name}"


def native_binary_path(module_path) -> Path:
    """The cached machine code of the native pieces of the module at ``module_path``,
    for this processor."""
    module_path = Path(module_path)
    return module_path.with_name(f"{module_path.stem}.native-{_native.host_tag()}.bin")


def _arg_kinds(args, shapes) -> list:
    """The argument list of :func:`~scooter.backends.native.native_function`: ``"x[]"``
    for an array argument, ``"x"`` for a float."""
    return [f"{a}[]" if a in shapes else a for a in args]


def native_module_ir(text, key):
    """LLVM IR of the ``_text_`` pieces of a generated module's text, and their signatures."""
    tree = ast.parse(text)
    lines = text.split("\n")
    chunks = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name.startswith(_TEXT_PREFIX):
            chunk = "\n".join(lines[node.lineno - 1:node.end_lineno])
            chunks.append(chunk.replace("def " + _TEXT_PREFIX, "def ", 1))
    return _native.translate("\n\n".join(chunks), piece_shapes(_sizes(tree)),
                            native_symbol(key, ""), names=NATIVE_PIECES)


#: IR built while a module text was written, for the backend that loads it next.
_IR_MEMO: dict = {}


def _native_pieces(pieces, key):
    """``(wrappers, texts)``: numba wrappers that call the native pieces, and the pieces' text.

    Raises :class:`~scooter.backends.native.Unsupported` when a piece cannot be translated.
    """
    tree = ast.parse(pieces)
    lines = pieces.split("\n")
    shapes = piece_shapes(_sizes(tree))
    _module, signatures = _native.translate(pieces, shapes, native_symbol(key, ""),
                                           names=NATIVE_PIECES)
    _IR_MEMO[key] = _module  # used by the backend that loads this text, if it is this process
    nodes = {node.name: node for node in tree.body
             if isinstance(node, ast.FunctionDef) and node.name in NATIVE_PIECES}
    inside = {i for node in nodes.values() for i in range(node.lineno - 1, node.end_lineno)}
    keep = [line for i, line in enumerate(lines) if i not in inside]
    texts, wrappers = [], []
    for name, node in nodes.items():
        text = "\n".join(lines[node.lineno - 1:node.end_lineno])
        texts.append(text.replace(f"def {name}(", f"def {_TEXT_PREFIX}{name}(", 1))
        args, returns_bool, written = signatures[name]
        kinds = _arg_kinds(args, shapes)
        passed = [x if x not in shapes or x in written else f"np.ascontiguousarray({x})"
                  for x in args]
        doc = ast.get_docstring(node) or ""
        call = f"_native_{name}({', '.join(passed)})"
        wrappers.append(
            f"_native_{name} = native_function({native_symbol(key, name)!r}, {kinds!r}, "
            f"{returns_bool})\n\n\n"
            f"def {name}({', '.join(args)}):\n"
            f'    """{doc.splitlines()[0] if doc else name}\n\n'
            f"    Native code compiled from {_TEXT_PREFIX}{name} below (scooter.backends.native).\n"
            f'    """\n'
            f"    {'return ' if returns_bool else ''}{call}\n")
    return "\n".join(keep).rstrip() + "\n\n\n" + "\n\n".join(wrappers), texts


def module_text(model, key, native=None) -> str:
    """The full text of the generated module, ending with its checksum line.

    With :func:`native_requested`, the pieces ``eval_dynamics``, ``eval_outputs``
    and ``sparse_solve`` stay in the module as plain functions (``_text_...``, not
    compiled by numba) and numba compiles small wrappers that call their native
    code instead; ``NATIVE`` in the module says which.
    """
    pieces, _digest = pieces_source(model)
    texts, is_native = [], False
    if native_requested(native):
        try:
            pieces, texts = _native_pieces(pieces, key)
            is_native = True
        except _native.Unsupported as exc:
            print(f"scooter: the generated pieces of model {model.name!r} cannot go straight to "
                  f"LLVM ({exc}); numba compiles them", file=sys.stderr)
    pieces = pieces.replace("\ndef ", "\n" + _DECORATORS["generated"] + "\ndef ")
    pieces = f"NATIVE = {is_native}\n" + pieces
    if texts:
        pieces += ("\n\n\n# The text the native pieces are compiled from (never run by numba).\n"
                   + "\n\n\n".join(texts))
    head = (f'"""Fast-backend module for model {model.name!r}, generated by scooter.backends.codegen.\n\n'
            "Do not edit: it is rebuilt when the model, the generator, the kernels of\n"
            "scooter.backends.numba_backend or the numba version change.\n"
            f'"""\nimport math\n\nimport numpy as np\nfrom numba import njit\n\n'
            "from scooter.backends.native import native_function\n\n"
            f'KEY = "{key}"\n')
    body = head + "\n" + pieces + "\n\n" + _kernel_source()
    digest = hashlib.sha256(body.encode()).hexdigest()
    return body + _CHECK_PREFIX + digest + "\n"


def _checksum_ok(path: Path) -> bool:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError):
        return False
    body, sep, last = text.rpartition(_CHECK_PREFIX)
    return bool(sep) and last.strip() == hashlib.sha256(body.encode()).hexdigest()


def ensure_module_file(model, path=None, key=None, say=None, native=None) -> bool:
    """Write the generated module of ``model`` unless a valid one exists; True if written.

    A file whose checksum line does not match its text (truncated, edited,
    half-written by a crashed process) is removed with its compiled code and
    generated anew. The write is atomic.
    """
    key = key or module_key(model, native)
    path = Path(path) if path is not None else generated_module_path(model, native)
    say = say or (lambda msg: None)
    if path.is_dir() or path.parent.is_file():
        raise IsADirectoryError(errno.EISDIR, "an entry of the wrong kind is in the way",
                                str(path if path.is_dir() else path.parent))
    if path.exists():
        if _checksum_ok(path):
            return False
        print(f"scooter: generated module {path} is corrupt; rebuilding it", file=sys.stderr)
        shutil.rmtree(path.parent / "__pycache__", ignore_errors=True)
        path.unlink(missing_ok=True)
    say(f"generating code for model {model.name!r} (common subexpressions)")
    text = module_text(model, key, native)
    # Create the file atomically and only if no other process has done so meanwhile:
    # rewriting it would change its modification time and invalidate numba's cache.
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    cache.atomic_write_bytes(tmp, text.encode())
    try:
        os.link(tmp, path)
    except FileExistsError:
        pass
    except OSError:  # no hard links on this file system
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    cache.mark(path.parent.parent)
    say(f"wrote {path} ({len(text.splitlines())} lines)")
    return True


def _drop_compiled(path: Path, function: str) -> None:
    """Remove numba's cache files (index and data) of one function of the module at ``path``."""
    for f in (path.parent / "__pycache__").glob(f"{path.stem}.{function}-*"):
        try:
            f.unlink(missing_ok=True)
        except OSError:  # a read-only folder: the file stays, and is never blessed
            pass


# ----------------------------------------------------------------------------------------
# Compiled code is verified before numba loads it.
# ----------------------------------------------------------------------------------------
#: The manifest beside the generated module: SHA-256 of every compiled file numba wrote
#: for it, recorded after a successful compilation (or load) of all entry points.
MANIFEST_NAME = "compiled.sha256.json"
_COMPILED_SUFFIXES = (".nbi", ".nbc")


def _compiled_files(path: Path):
    """numba's index and data files of the module at ``path`` (sorted)."""
    folder = path.parent / "__pycache__"
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return []
    return [f for f in entries if f.name.startswith(path.stem + ".")
            and f.suffix in _COMPILED_SUFFIXES]


def _sha256_file(f: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    except OSError:  # unreadable, or a directory in its place
        return None
    return h.hexdigest()


def read_manifest(path: Path) -> dict:
    """``{file name: sha256}`` of the compiled files recorded for the module at ``path``."""
    try:
        data = json.loads((path.parent / MANIFEST_NAME).read_text())
        files = data["files"]
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
            return {}
        return files
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def unverified_compiled(path: Path) -> list:
    """Compiled files of the module at ``path`` that are not in its manifest as they are.

    A file missing from the manifest (written by a run that did not finish, or
    by hand) counts as unverified, as does one whose SHA-256 differs (damaged).
    """
    recorded = read_manifest(path)
    return [f for f in _compiled_files(path) if recorded.get(f.name) != _sha256_file(f)]


def _function_of(path: Path, f: Path) -> str:
    """``"evaluate"`` from ``scooter_numba_<key>.evaluate-123.py311.1.nbc``."""
    return f.name[len(path.stem) + 1:].split("-", 1)[0]


def discard_unverified(path: Path) -> list:
    """Remove every compiled file of a function with an unverified file; their names.

    Called before the module is imported, so that numba never loads machine
    code that was not recorded after a successful compile. Prints one line
    when something is discarded.
    """
    bad = unverified_compiled(path)
    functions = sorted({_function_of(path, f) for f in bad})
    for name in functions:
        _drop_compiled(path, name)
    if functions:
        print(f"scooter: compiled code of {', '.join(functions)} in {path.parent} failed its "
              "checksum (damaged or unrecorded); discarded, recompiling", file=sys.stderr)
    return functions


def write_manifest(path: Path) -> None:
    """Record the SHA-256 of the module's compiled files (atomically); silent if read-only."""
    files = {f.name: digest for f in _compiled_files(path)
             if (digest := _sha256_file(f)) is not None}
    text = json.dumps({"module": path.name, "files": files}, indent=1, sort_keys=True) + "\n"
    try:
        cache.atomic_write_bytes(path.parent / MANIFEST_NAME, text.encode())
    except OSError:
        pass


def _entry_points_recorded(path: Path) -> bool:
    """Every entry point has a verified index file (a read-only cache is usable as it is)."""
    names = {_function_of(path, f) for f in _compiled_files(path) if f.suffix == ".nbi"}
    return all(name in names for k, role in KERNELS if role == "entry" for name in [k.__name__])


def _register_locator() -> None:
    """Put scooter's locator first in numba's list (see :class:`ScooterCacheLocator`)."""
    from numba.core import caching
    locators = caching.CacheImpl._locator_classes
    if not any(getattr(c, "_scooter", False) for c in locators):
        locators.insert(0, _locator_class(caching))


def _locator_class(caching):
    base = caching.InTreeCacheLocator

    class ScooterCacheLocator(base):
        """numba's in-tree locator (``__pycache__`` beside the module), for scooter's modules only.

        Unlike numba's own it also serves a read-only folder (loading works; scooter
        switches saving off there), so that numba never falls back to caching
        scooter's code under ``~/.cache/numba`` or ``$NUMBA_CACHE_DIR``.
        """

        _scooter = True

        def ensure_cache_path(self):
            path = self.get_cache_path()
            if not os.path.isdir(path):
                os.makedirs(path, exist_ok=True)

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.path.basename(py_file).startswith(MODULE_PREFIX):
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:  # no folder and none can be made: reads find nothing
                pass
            return self

    return ScooterCacheLocator


def _no_saving(module) -> None:
    """Switch off numba's cache writes for every compiled function of ``module``."""
    for obj in vars(module).values():
        fc = getattr(obj, "_cache", None)
        if fc is not None and hasattr(fc, "save_overload"):
            fc.save_overload = lambda sig, data: None


def _import_path(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _writable(folder: Path) -> bool:
    from ..toolkit.atomic import can_write
    return folder.is_dir() and can_write(folder)


def _temporary_module(model, key, native=None) -> Path:
    """The generated module written to a fresh temporary folder, removed when Python exits."""
    import atexit
    import tempfile
    folder = Path(tempfile.mkdtemp(prefix="scooter-numba-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    path = folder / f"{MODULE_PREFIX}{key[:24]}.py"
    path.write_text(module_text(model, key, native))
    return path


def entry_calls(mod) -> dict:
    """``{name: call}``: a call of each entry point of the generated module ``mod``
    with arguments of the types used at run time, which makes numba compile it (or
    load it from its cache)."""
    n, m = mod.N, mod.M
    q, y = np.zeros(n), np.zeros(2 * n)
    p, u = np.ones(mod.NP), np.zeros(mod.NU)
    k, npoints = mod.NBODIES, mod.NPOINTS
    spec = np.array([0.0, -1.0, -1.0, 0.0, 0.0])
    RK = _rk45_tables()
    bufs = {}

    def buf():
        if "buf" not in bufs:
            bufs["buf"] = np.zeros(mod.buffer_size())
        return bufs["buf"]

    return {
        "buffer_size": lambda: mod.buffer_size(),
        "workspace": lambda: mod.workspace(buf()),
        "evaluate": lambda: mod.evaluate(0.0, y, p, u, 50.0, 50.0, buf(), 2, y.copy()),
        "inputs_at": lambda: mod.inputs_at(0.0, y, spec, u.copy()),
        "outputs": lambda: mod.outputs(q, p, np.zeros((k, 3)), np.zeros((k, 3, 3)),
                                       np.zeros((npoints, 3)), np.zeros(1)),
        "dopri5": lambda: mod.dopri5(
            1, 0.0, 0.0, y.copy(), y.copy(), np.zeros(m), np.zeros(5), np.zeros(5, np.int64),
            p, spec, 50.0, 50.0, 1e-3, 1e-6, 1.0, 1.0, -np.ones(5), np.zeros(1), np.zeros(2),
            np.zeros((2, 2 * n)), np.ones(3), *RK, buf()),
    }


#: Seconds the backend waits for the second compiling process before compiling itself.
_SECOND_PROCESS_TIMEOUT = 900


def _parallel_compile() -> bool:
    """Whether a second process may compile the integrator: two cores or more, and not
    switched off with ``SCOOTER_PARALLEL_COMPILE=0``."""
    if os.environ.get("SCOOTER_PARALLEL_COMPILE", "1").strip().lower() in ("0", "no", "off",
                                                                          "false"):
        return False
    return (os.cpu_count() or 1) >= 2 and bool(sys.executable)


def _second_process(path: Path, key: str, entry: str):
    """Start ``python -c`` compiling ``entry`` of the module at ``path`` into numba's cache.

    The process shares the cache folder; numba writes its files under temporary names
    and renames them, so the two processes never see half a file. Returns the
    ``Popen`` object, or None if it cannot be started.
    """
    root = str(Path(__file__).resolve().parents[2])
    code = ("import sys\n"
            f"sys.path.insert(0, {root!r})\n"
            "from scooter.backends.numba_backend import compile_in_this_process\n"
            f"sys.exit(compile_in_this_process({str(path)!r}, {key!r}, {entry!r}))\n")
    try:
        return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def compile_in_this_process(path, key, entry) -> int:
    """The second process's work (:func:`_second_process`): load the generated module at
    ``path`` and its native pieces, and compile ``entry`` into numba's cache; 0 if done."""
    path = Path(path)
    _register_locator()
    mod = _import_path(path, path.stem)
    if getattr(mod, "NATIVE", False):
        symbols = [native_symbol(key, name) for name in NATIVE_PIECES]
        _native.load_or_build(native_binary_path(path),
                              lambda: native_module_ir(path.read_text(), key)[0],
                              symbols, write=False)
    entry_calls(mod)[entry]()
    return 0


class _Workspace:
    """One thread's scratch arrays: the flat buffer and its views, and the output arrays."""

    def __init__(self, mod, n, k, npoints):
        self.buf = np.zeros(mod.buffer_size())
        (self.L, self.lqd, self.Mhat, self.Qhat, self.Qhat_v, self.r, self.C, self.D, self.E,
         self.Ddot_qd, self.Edot, self.Mq, self.fq, self.A, self.x) = mod.workspace(self.buf)
        self.pos = np.zeros((k, 3))
        self.rot = np.zeros((k, 3, 3))
        self.pts = np.zeros((npoints, 3))
        self.pot = np.zeros(1)
        self.dy = np.zeros(2 * n)


class NumbaBackend(Backend):
    """Generated code compiled with numba; see the module docstring (book section 10.3).

    Parameters
    ----------
    model : DerivedModel
    progress : bool
        Print what is generated and compiled (to stderr).
    native : bool, optional
        Compile the generated pieces straight to LLVM (:mod:`~scooter.backends.native`)
        or, with False, with numba like the kernels; default: :func:`native_requested`.
        The attribute ``native`` says which was done (a piece the translator does
        not know makes it False).
    """

    name = "numba"

    def __init__(self, model, progress: bool = True, native=None):
        super().__init__(model)
        start = time.perf_counter()
        self._say = _say_factory(progress, start)
        self._native_wanted = native_requested(native)
        self._key = module_key(model, self._native_wanted)
        self.module_path = generated_module_path(model, self._native_wanted)
        self._mod = self._load_module(model)
        t_module = time.perf_counter()
        self._load_native()
        t_native = time.perf_counter()
        self._point_names = list(model.points)
        self._compile_entry_points()
        self._tls = threading.local()
        self._n2 = 2 * self.n
        self._evaluate = self._mod.evaluate
        self.build_seconds = time.perf_counter() - start
        #: Where the build went (s): the module (generated, or read) and imported; the
        #: native pieces (compiled, or loaded); the numba entry points (compiled, or
        #: loaded). ``make bench`` reports them for the cold and the warm start.
        self.build_phases = {"module_s": t_module - start, "native_s": t_native - t_module,
                             "numba_s": start + self.build_seconds - t_native}
        self._say(f"ready in {self.build_seconds:.1f} s")

    # -- building --------------------------------------------------------------------------
    def _load_module(self, model):
        """Write (if needed), verify and import the generated module.

        Three cases: a writable cache folder (compiled files that fail their
        checksum are discarded first); a read-only folder whose compiled code is
        complete and verified (used as it is, numba's saving switched off); and
        anything else (no folder, read-only and incomplete, an entry in the way):
        the module goes to a temporary folder removed at exit, so the run works
        but nothing is cached.
        """
        path = self.module_path
        name = path.stem
        self._cache_mode = "writable"
        if name in sys.modules and getattr(sys.modules[name], "KEY", None) == self._key:
            return sys.modules[name]
        _register_locator()
        problem = None
        try:
            ensure_module_file(model, path, self._key, self._say, self._native_wanted)
        except OSError as exc:
            problem = f"cannot write {path} ({exc.strerror or type(exc).__name__})"
        if problem is None and _writable(path.parent) and (
                not (path.parent / "__pycache__").exists()
                or _writable(path.parent / "__pycache__")):
            discard_unverified(path)
            stuck = unverified_compiled(path)
            if not stuck:
                return _import_path(path, name)
            problem = f"cannot remove {stuck[0]} (a folder in the way?)"
        if problem is None:
            if not unverified_compiled(path) and _entry_points_recorded(path):
                print(f"scooter: cache folder {path.parent} is read-only: using its verified "
                      "compiled code as it is (nothing new will be cached)", file=sys.stderr)
                self._cache_mode = "read-only"
                module = _import_path(path, name)
                _no_saving(module)
                return module
            problem = f"{path.parent} is read-only and its compiled code is incomplete"
        print(f"scooter: {problem}: compiling in a temporary folder; nothing will be cached",
              file=sys.stderr)
        self._cache_mode = "temporary"
        self.module_path = path = _temporary_module(model, self._key, self._native_wanted)
        return _import_path(path, name)

    def native_path(self) -> Path:
        """The cached machine code of the native pieces, for this processor."""
        return native_binary_path(self.module_path)

    def _load_native(self):
        """Publish the machine code of the native pieces (cached or compiled now).

        Before any numba function of the module runs: their code calls it by name.
        """
        self.native = bool(getattr(self._mod, "NATIVE", False))
        if not self.native:
            return
        symbols = [native_symbol(self._key, name) for name in NATIVE_PIECES]
        if all(_native.published(s) for s in symbols):
            return
        t0 = time.perf_counter()

        def build():
            self._say("compiling the generated pieces straight to machine code (LLVM) ...")
            ir = _IR_MEMO.pop(self._key, None)
            if ir is None:
                ir = native_module_ir(self.module_path.read_text(), self._key)[0]
            return ir

        _addresses, loaded = _native.load_or_build(
            self.native_path(), build, symbols, say=self._say,
            write=self._cache_mode != "read-only")
        self._say(f"{'loaded' if loaded else 'compiled'} the native pieces in "
                  f"{time.perf_counter() - t0:.1f} s")

    def native_piece(self, name):
        """Piece ``name`` (of :data:`NATIVE_PIECES`) as a Python callable over ctypes.

        The native machine code when the pieces went straight to LLVM; otherwise
        the generated Python text, run by the interpreter. For tests and the book.
        """
        if name not in NATIVE_PIECES:
            raise ValueError(f"name must be one of {NATIVE_PIECES}, not {name!r}")
        text = self.module_path.read_text()
        if not self.native:
            i = text.index(f"def {name}(")
            namespace = {"math": math, "np": np}
            exec(codegen_math_imports(text[i:]) + text[i:text.index("\n\n\n", i)],  # noqa: S102
                 namespace)
            return namespace[name]
        _module, signatures = native_module_ir(text, self._key)
        args, returns_bool, _written = signatures[name]
        return _native.python_callable(native_symbol(self._key, name),
                                      _arg_kinds(args, piece_shapes(_sizes(ast.parse(text)))),
                                      returns_bool)

    def _compile_entry_points(self):
        """Compile (or load from numba's cache) each entry point, with progress messages.

        With a writable cache and two or more cores, the integrator ``dopri5`` (the
        longest compilation now that the pieces are native) is compiled by a second
        process at the same time (:func:`_second_process`); this one then loads it
        from the cache. If that process fails, this one compiles it.
        """
        mod = self._mod
        calls = entry_calls(mod)
        helper = None
        if (self._cache_mode == "writable" and not mod.dopri5.signatures
                and _parallel_compile() and not any(
                (self.module_path.parent / "__pycache__").glob(
                    f"{self.module_path.stem}.dopri5-*.nbi"))):
            helper = _second_process(self.module_path, self._key, "dopri5")
            if helper is not None:
                self._say("compiling dopri5 in a second process meanwhile")
        t_all = time.perf_counter()
        loaded = 0
        try:
            for i, (name, call) in enumerate(calls.items(), 1):
                if helper is not None and name == "dopri5":
                    helper = self._wait_for(helper, i, len(calls))
                loaded += self._compile_one(mod, name, call, i, len(calls))
        finally:
            if helper is not None and helper.poll() is None:
                helper.kill()
                helper.wait()
        for name in calls:  # from now on a call with other types raises TypeError
            getattr(mod, name).disable_compile()
        if self._cache_mode == "writable":  # all compiled or loaded: bless what is on disk
            write_manifest(self.module_path)
        if loaded:
            self._say(f"loaded {loaded} compiled functions from the cache in "
                      f"{time.perf_counter() - t_all:.1f} s")

    def _wait_for(self, helper, i, total):
        """Wait for the second process; None when it compiled its entry point."""
        t0 = time.perf_counter()
        self._say(f"[{i}/{total}] waiting for the second process (dopri5) ...")
        try:
            code = helper.wait(timeout=_SECOND_PROCESS_TIMEOUT)
        except subprocess.TimeoutExpired:
            helper.kill()
            helper.wait()
            code = "timed out"
        if code != 0:
            self._say(f"[{i}/{total}] the second process failed ({code}): compiling dopri5 here")
        else:
            self._say(f"[{i}/{total}] the second process compiled dopri5 "
                      f"(waited {time.perf_counter() - t0:.1f} s)")
        return None

    def _compile_one(self, mod, name, call, i, total):
        """Compile or load one entry point; 1 if it came from the cache."""
        dispatcher = getattr(mod, name)
        if dispatcher.signatures:
            return 0
        t0 = time.perf_counter()
        cached = any((self.module_path.parent / "__pycache__").glob(
            f"{self.module_path.stem}.{name}-*.nbi"))
        if not cached:
            hint = " (the generated pieces: the longest step)" if name == "evaluate" else ""
            self._say(f"[{i}/{total}] compiling {name}{hint} ...")
        try:
            call()
        except Exception as exc:  # an unreadable numba cache: drop it and compile anew
            if dispatcher.signatures:
                raise
            print(f"scooter: numba cache of {name} is unreadable ({type(exc).__name__}); "
                  "recompiling it", file=sys.stderr)
            _drop_compiled(self.module_path, name)
            try:
                call()
            except Exception:  # a function it calls is unreadable too: drop them all
                shutil.rmtree(self.module_path.parent / "__pycache__", ignore_errors=True)
                call()
        if dispatcher.stats.cache_hits:
            return 1
        self._say(f"[{i}/{total}] compiled {name} in {time.perf_counter() - t0:.1f} s")
        if cached:
            self._say("  (its cached machine code was stale or for another processor)")
        return 0

    def _ws(self):
        """This thread's workspace (made on its first use): threads never share scratch."""
        try:
            return self._tls.ws
        except AttributeError:
            ws = self._tls.ws = _Workspace(self._mod, self.n, len(self.model.body_names),
                                           len(self._point_names))
            return ws

    def _run(self, t, q, qd, p, u, level, alpha=50.0, beta=50.0):
        ws = self._ws()
        y = np.concatenate((_f(q), _f(qd)))
        status = self._mod.evaluate(float(t), y, _f(p), _f(u), float(alpha), float(beta),
                                    ws.buf, level, ws.dy)
        return ws, status

    # -- hooks -------------------------------------------------------------------------------
    def mass_matrix_and_forces(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 1)
        return ws.Mq.copy(), ws.fq.copy()

    def constraint_terms(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 0)
        return ws.C.copy(), ws.D.copy(), ws.E.copy(), ws.Ddot_qd.copy(), ws.Edot.copy()

    def _outputs(self, q, p):
        ws = self._ws()
        self._mod.outputs(_f(q), _f(p), ws.pos, ws.rot, ws.pts, ws.pot)
        return ws

    def body_positions(self, q, p):
        return self._outputs(q, p).pos.copy()

    def body_rotations(self, q, p):
        return self._outputs(q, p).rot.copy()

    def points(self, q, p):
        return dict(zip(self._point_names, self._outputs(q, p).pts.copy()))

    def potential_energy(self, q, p):
        return float(self._outputs(q, p).pot[0])

    # -- faster shared methods (same numbers as the base class) ------------------------------
    def accelerations(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        ws, status = self._run(t, q, qd, p, u, 2, alpha, beta)
        if status == 1:
            raise np.linalg.LinAlgError("Singular matrix")
        n = self.n
        return ws.x[:n].copy(), ws.x[n:].copy()

    def rhs(self, t, y, p, u, alpha=50.0, beta=50.0):
        n2 = self._n2
        if len(y) != n2:
            raise ValueError(f"the state y must have {n2} entries, got {len(y)}")
        dy = np.empty(n2)
        buf = self._ws().buf
        try:  # the fast path: float64 arrays and floats, as compiled
            status = self._evaluate(t, y, p, u, alpha, beta, buf, 2, dy)
        except TypeError:  # anything else is converted (numba does not compile anew)
            status = self._mod.evaluate(float(t), _f(y), _f(p), _f(u), float(alpha),
                                        float(beta), buf, 2, dy)
        if status == 1:
            raise np.linalg.LinAlgError("Singular matrix")
        return dy

    def residuals(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 0)
        return np.concatenate([ws.C, ws.D[self.mh:] @ _f(qd)])

    def kinetic_energy(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 1)
        qd = _f(qd)
        return 0.5 * float(qd @ ws.Mq @ qd)

    def sample(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        """Everything a result stores about one state: one solve and one output evaluation.

        Returns a dict with ``lam`` (m, NaN for a singular matrix), ``residual``
        (m), ``energy`` (J), ``positions`` (k, 3), ``rotations`` (k, 3, 3) and
        ``points`` (dict name -> (3,)).
        """
        n = self.n
        qd = _f(qd)
        ws, status = self._run(t, q, qd, p, u, 2, alpha, beta)
        lam = np.full(self.m, np.nan) if status == 1 else ws.x[n:].copy()
        residual = np.concatenate([ws.C, ws.D[self.mh:] @ qd])
        kinetic = 0.5 * float(qd @ ws.Mq @ qd)
        self._outputs(q, p)
        return {"lam": lam, "residual": residual, "energy": kinetic + float(ws.pot[0]),
                "positions": ws.pos.copy(), "rotations": ws.rot.copy(),
                "points": dict(zip(self._point_names, ws.pts.copy()))}

    # -- the compiled integrator -------------------------------------------------------------
    @staticmethod
    def integrate(be, sc, p, y0, t_grid, *, alpha, beta, rtol, atol, method, say,
                  max_steps=None, min_step=None, falls=None, max_roll=None,
                  liftoff_tolerance=None):
        """Dormand-Prince 5(4) in machine code; the contract of
        :func:`scooter.backends.integration.integrate_scipy`.

        Only ``method="RK45"`` is compiled; other methods, and inputs without a
        compiled form (``sc.compiled_inputs(model)`` None), are handed to the
        scipy stepping loop. ``falls`` (:class:`~scooter.backends.integration.FallCriteria`)
        defaults to the model's, with ``max_roll`` and ``liftoff_tolerance``. The run
        is done in ten chunks so that progress can be reported between them (the
        chunks do not change the steps). Each call has a scratch buffer of its
        own, so threads may share ``be``.
        """
        from .integration import (DEFAULT_MAX_STEPS, DEFAULT_MIN_STEP, FallCriteria,
                                   guard_reason, integrate_scipy)
        max_steps = DEFAULT_MAX_STEPS if max_steps is None else max_steps
        min_step = DEFAULT_MIN_STEP if min_step is None else min_step
        if falls is None:
            falls = FallCriteria.for_model(be.model, max_roll, liftoff_tolerance)
        spec = be.scenario_spec(sc) if method == "RK45" else None
        if spec is None:
            return integrate_scipy(be, sc, p, y0, t_grid, alpha=alpha, beta=beta, rtol=rtol,
                                   atol=atol, falls=falls, method=method, say=say,
                                   max_steps=max_steps, min_step=min_step)
        wall0 = time.perf_counter()
        mod = be._mod
        n, m = be.n, be.m
        p = _f(p)
        reasons = falls.reasons()
        failures = {2: "Singular matrix", 3: "the accelerations became non-finite",
                    4: "Required step size is less than spacing between numbers."}
        t_grid = _f(t_grid)
        t_end = float(t_grid[-1])
        tol = float(falls.liftoff_tolerance)
        max_roll = float(falls.max_roll)
        fall = falls.kernel_array()
        y = _f(y0).copy()
        f = np.zeros(2 * n)
        lam = np.zeros(m)
        out_t = np.zeros(len(t_grid) + 1)
        out_y = np.zeros((len(t_grid) + 1, 2 * n))
        out_y[0] = y
        fstate = np.array([0.0, 0.0, 0.0, float(max_steps), float(min_step)])
        # t, h_abs, t_fall, max_steps, h_min
        istate = np.array([1, 1, 0, 0, -1], dtype=np.int64)   # k_next, n_out, steps, rhs, event
        g_prev = np.ones(3)
        RK = _rk45_tables()
        args = (y, f, lam, fstate, istate, p, spec, float(alpha), float(beta), float(rtol),
                float(atol), max_roll, tol, fall, t_grid, out_t, out_y, g_prev, *RK,
                np.zeros(mod.buffer_size()))

        def finish(fell_at, reason):
            k = int(istate[1])
            return (out_t[:k].copy(), out_y[:k].copy(), fell_at, reason, int(istate[2]),
                    int(istate[3]))

        code = mod.dopri5(0, 0.0, t_end, *args)
        if code != 0:
            return finish(0.0, f"the integrator failed: {failures[code]}")
        g_prev[:] = falls.events(y, lam)
        if np.any(g_prev <= 0):
            return finish(0.0, reasons[int(np.argmax(g_prev <= 0))] + " at the start")
        for chunk in range(1, 11):
            t_stop = t_end if chunk == 10 else t_end * chunk / 10
            code = mod.dopri5(1, t_stop, t_end, *args)
            if code == 1:
                return finish(float(fstate[2]), reasons[int(istate[4])])
            if code in (5, 6):  # stopped by a guard: the last accepted state ends the output
                k = int(istate[1])
                if out_t[k - 1] < fstate[0]:
                    out_t[k], out_y[k] = fstate[0], y
                    istate[1] += 1
                reason = guard_reason("steps" if code == 5 else "step size", float(fstate[2]),
                                      int(istate[2]), method, max_steps, min_step)
                return finish(float(fstate[2]), reason)
            if code > 1:
                return finish(float(fstate[2]), f"the integrator failed: {failures[code]}")
            say(f"[simulate {sc.name}] t = {fstate[0]:6.2f} s of {t_end:g} s "
                f"({100 * fstate[0] / t_end:3.0f} %), {time.perf_counter() - wall0:.2f} s wall "
                "(compiled)")
            if fstate[0] >= t_end:
                break
        return finish(None, None)

    def scenario_spec(self, sc):
        """The kernel's input spec of ``sc`` (``sc.compiled_inputs(model)``), or None.

        ``[K, i_tau, i_f, A, w]`` for the kernel ``scenario_inputs``, followed by a
        controller's compiled block (kernel ``controlled_inputs``); None when the
        inputs have no compiled form (the scipy loop runs them instead).
        """
        make = getattr(sc, "compiled_inputs", None)
        return None if make is None else make(self.model)


def _rk45_tables():
    """``(A, B, C, E, P)`` of scipy's RK45 (Dormand-Prince 5(4), Shampine's interpolant)."""
    from scipy.integrate import RK45
    return (np.ascontiguousarray(RK45.A, dtype=float), np.ascontiguousarray(RK45.B, dtype=float),
            np.ascontiguousarray(RK45.C, dtype=float), np.ascontiguousarray(RK45.E, dtype=float),
            np.ascontiguousarray(RK45.P, dtype=float))


def _f(x):
    return np.ascontiguousarray(x, dtype=float)


def _say_factory(enabled, start):
    def say(msg):
        if enabled:
            print(f"[numba {time.perf_counter() - start:5.1f} s] {msg}", file=sys.stderr,
                  flush=True)
    return say

"""The numba kernels of the fast backend (book section 10.3).

Numerical assembly (``M = L^T Mhat L`` and the generalised forces summed over
the non-zeros), the augmented system with its Baumgarte right-hand side, a
dense LU solve with partial pivoting, the scenario's and the controller's
inputs (:meth:`scooter.models.control_law.StateFeedback.compiled`), the fall
events and the Dormand-Prince 5(4) integrator ``dopri5`` with the step-size
control, initial step and dense output of ``scipy.integrate.RK45``.

These are ordinary Python functions, listed in :data:`KERNELS`; their text is
copied into the generated module (:mod:`scooter.backends.numba_module`) and
compiled there, so that a whole run stays in machine code.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["KERNELS", "rk45_tables", "RHS_C_ARGS", "rhs_c_signature"]

#: The arguments of :func:`rhs_c` after the address, for ``call_rhs``
#: (:func:`scooter.backends.native.function_at_address`).
RHS_C_ARGS = ("t", "y[]", "dy[]", "lam[]", "p[]", "spec[]", "n_spec:i", "alpha", "beta",
              "buf[]", "row[]", "u[]")


def rhs_c_signature():
    """numba's signature of :func:`rhs_c`: an int64 status of doubles, pointers and an int64."""
    from numba.core import types
    kinds = {"[]": types.CPointer(types.float64), ":i": types.int64}
    return types.int64(*[kinds.get(a[-2:], types.float64) for a in RHS_C_ARGS])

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


def assemble_loops(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f):
    """``M = L^T Mhat L`` and ``f = L^T (Qhat + Qhat_v - Mhat l qd)`` over the non-zeros.

    For each non-zero ``Mhat[i, j]`` the outer product of the non-zeros of rows ``i``
    and ``j`` of ``L`` is added to ``M`` (book section 3.3, as the thesis' integration
    file does). The native ``assemble`` does the same, written out (same order, same
    bits: :func:`scooter.backends.codegen.assembly_source`); these loops serve when
    numba compiles the pieces (written out, they would cost numba far more to compile).
    """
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


def augmented_matrix(D, Mq, A):
    """Fill ``A = [[M, D^T], [D, 0]]`` (book section 5.3), for the dense solve.

    Its right-hand side ``b = [f; gamma]`` is ``right_side``'s, which the refused sparse
    solve left untouched. Helpers take the arrays they use: at the kernels' level they
    are called, not inlined, and the workspace's tuple of 15 arrays would be copied at
    every call.
    """
    for i in range(N):
        for j in range(N):
            A[i, j] = Mq[i, j]
        for j in range(M):
            A[i, N + j] = D[j, i]
            A[N + j, i] = D[j, i]
    for i in range(M):
        for j in range(M):
            A[N + i, N + j] = 0.0


def right_side_loops(qd, alpha, beta, C, D, E, Ddot_qd, Edot, f, b):
    """``b = [f; gamma]``, ``gamma = -Ddot qd - Edot - 2 alpha (D qd + E) - beta^2 [C; 0]``
    (book section 5.3): the module's ``right_side`` when numba compiles the pieces
    (natively it is written out over the non-zeros of ``D``,
    :func:`scooter.backends.codegen.right_side_source`)."""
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


def solve_augmented(qd, alpha, beta, C, D, E, Ddot_qd, Edot, Mq, f, A, b, row):
    """``[qdd; lambda]`` into ``b``: the generated sparse LU, else dense LU; False if singular.

    ``sparse_solve`` (static pivot order, see :func:`scooter.backends.codegen.pivot_order`)
    refuses a pivot that is zero or small against its column; then ``A`` is
    filled and solved with partial pivoting, which also decides singularity.
    """
    right_side(qd, alpha, beta, C, D, E, Ddot_qd, Edot, f, b)
    if sparse_solve(Mq, D, b):
        return True
    augmented_matrix(D, Mq, A)       # a refused sparse solve leaves b as it was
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


def evaluate(t, y, p, u, alpha, beta, buf, level, dy):
    """Fill the workspace in ``buf`` up to ``level`` at the state ``y = [q; qd]`` (entry point).

    Level 0: the body-level pieces (``C, D, E, Ddot qd, Edot``, ...); 1: also
    ``M`` and ``Q + Qv``; 2: also the augmented solve, leaving ``[qdd; lambda]``
    in ``b`` and ``dy = [qd; qdd]``. Returns 0 on success, 1 for a singular
    matrix, 2 for non-finite results, 3 when ``y``, ``p``, ``u`` or ``dy`` has the
    wrong length (nothing is read then: the pieces do not check their indices).
    """
    if y.size != 2 * N or p.size != NP or u.size != NU or dy.size != 2 * N:
        return 3
    q = y[:N]
    qd = y[N:]
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = workspace(buf)
    eval_dynamics(t, q, qd, p, u, L, lqd, Mhat, Qhat, Qhat_v, C, D, E, Ddot_qd, Edot)
    if level >= 1:
        assemble(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f)
    if level >= 2:
        if not solve_augmented(qd, alpha, beta, C, D, E, Ddot_qd, Edot, Mq, f, A, b,
                               buf[buf.size - (N + M):]):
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

    ``spec[:5]`` is the scenario (:func:`scenario_inputs`); ``spec[5:7] = [i_w, w_0]``
    a brake's friction law (``u[i_tau] *= tanh(y[i_w] / w_0)``, book section 8.5;
    ``i_w = -1``: none). A longer ``spec``
    continues with the block of :meth:`scooter.analysis.control.StateFeedback.compiled`:
    ``n_x, n_v, i_T, T_max, i_xd, i_yd, i_psi, t0, t_s, ff0, ff1``, then the state
    indices, ``a, b, c`` (n_x each), the table's speeds (n_v) and gains (n_v x n_x,
    by rows): ``u[i_T] += sat(ff0 + ff1 s - sum_k K_k(v) (y[i_k] - r_k(t)), T_max)``.
    """
    scenario_inputs(t, spec, u)
    i_hold = int(spec[5])
    if i_hold >= 0:     # a brake: it opposes the wheel's spin y[i_hold], smoothly near rest
        u[int(spec[1])] *= math.tanh(y[i_hold] / spec[6])
    if spec.size <= 7:
        return
    o = 7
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


def rhs_c(t, y_p, dy_p, lam_p, p_p, spec_p, n_spec, alpha, beta, buf_p, row_p, u_p):
    """``dy = [qd; qdd]`` and ``lam`` at ``(t, y)`` with the scenario's (and controller's) inputs.

    Behind a C signature (``numba.cfunc``; arrays as data pointers, ``n_spec`` the length
    of ``spec``): ``dopri5`` calls it by address (``call_rhs``), so compiling the integrator
    does not compile the model's call tree (book section 10.3). Status as :func:`evaluate`.
    """
    n2 = 2 * N
    y = carray(y_p, (n2,))
    dy = carray(dy_p, (n2,))
    lam = carray(lam_p, (M,))
    p = carray(p_p, (NP,))
    u = carray(u_p, (NU,))
    controlled_inputs(t, y, carray(spec_p, (n_spec,)), u)
    q = y[:N]
    qd = y[N:]
    L, lqd, Mhat, Qhat, Qhat_v, r, C, D, E, Ddot_qd, Edot, Mq, f, A, b = workspace(
        carray(buf_p, (buffer_size(),)))
    eval_dynamics(t, q, qd, p, u, L, lqd, Mhat, Qhat, Qhat_v, C, D, E, Ddot_qd, Edot)
    assemble(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f)
    if not solve_augmented(qd, alpha, beta, C, D, E, Ddot_qd, Edot, Mq, f, A, b,
                           carray(row_p, (N + M,))):
        return 1
    status = 0
    for i in range(N):
        dy[i] = qd[i]
        dy[N + i] = b[i]
        if not math.isfinite(b[i]):
            status = 2
    for i in range(M):
        lam[i] = b[N + i]
        if not math.isfinite(b[N + i]):
            status = 2
    return status


def rms_norm_scaled(x, scale):
    """``sqrt(mean((x / scale)^2))``, scipy's error norm."""
    s = 0.0
    for i in range(x.size):
        v = x[i] / scale[i]
        s += v * v
    return math.sqrt(s / x.size)


def fall_events(y, lam, max_roll, tol, fall, g):
    """Positive while upright, loaded and steerable: roll, two normal forces, steer.

    ``fall = [i_roll, i_a, s_a, i_b, s_b, i_steer, max_steer]``
    (:meth:`FallCriteria.kernel_array`): ``g = [max_roll - |y[i_roll]|, s_a lam[i_a] +
    tol, s_b lam[i_b] + tol, max_steer - |y[i_steer]|]``; an index -1 switches its
    event off (``g = 1``).
    """
    i = int(fall[0])
    g[0] = max_roll - abs(y[i]) if i >= 0 else 1.0
    for k in range(2):
        j = int(fall[1 + 2 * k])
        g[1 + k] = fall[2 + 2 * k] * lam[j] + tol if j >= 0 else 1.0
    i = int(fall[5])
    g[3] = fall[6] - abs(y[i]) if i >= 0 else 1.0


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
           buf, rhs):
    """Dormand-Prince 5(4) with the control of ``scipy.integrate.RK45`` (entry point).

    ``mode = 0`` starts: ``f = f(0, y)``, ``lam`` and scipy's initial step
    (``select_initial_step``, order 4) into ``fstate[1]``; two right-hand sides.
    ``mode = 1`` steps from ``fstate[0]`` until ``t >= t_stop`` (steps are only
    clipped at ``t_end``, so chunks do not change the steps). Error norm: RMS of
    ``err / (atol + rtol max(|y|, |y_new|))``; safety 0.9, factors in [0.2, 10],
    exponent -1/5. After each accepted step the four stop events (:func:`fall_events`:
    roll, two normal forces, steer) are checked; a sign change is located by
    bisection on the dense output to 1e-10 s; the output grid points passed are
    written to ``out_t, out_y`` with the 4th-order interpolant.

    Carried between calls: ``y, f`` (FSAL derivative), ``lam``, ``g_prev``,
    ``fstate = [t, h_abs, t_fall, max_steps, h_min]``, ``istate = [k_next, n_out,
    n_steps, n_rhs, event]``. The guards: at most ``max_steps`` accepted steps in
    all, and no step shorter than ``h_min`` (s) except the last one, clipped at
    ``t_end``. Returns 0 (done), 1 (a fall event, index in ``istate[4]``, time in
    ``fstate[2]``), 2 (singular matrix), 3 (non-finite accelerations), 4 (step
    size below the spacing of doubles), 5 (step budget used up), 6 (step size
    below ``h_min``); on 2-6 ``fstate[2]`` is the time of the last accepted step.

    The right-hand side is :func:`rhs_c` at the address ``rhs``.
    """
    n2 = y.size
    n_stages = RK_B.size
    row = np.empty(N + M)
    u = np.empty(NU)
    lam_tmp = np.empty(M)
    y_tmp = np.empty(n2)
    if mode == 0:
        status = call_rhs(rhs, 0.0, y, f, lam, p, spec, spec.size, alpha, beta, buf, row, u)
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
        status = call_rhs(rhs, h0, y_tmp, f1, lam_tmp, p, spec, spec.size, alpha, beta, buf,
                          row, u)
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
    dy_tmp = np.empty(n2)
    g_new = np.empty(g_prev.size)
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
                status = call_rhs(rhs, t + RK_C[s] * h, y_tmp, K[s], lam_tmp, p, spec,
                                  spec.size, alpha, beta, buf, row, u)
                istate[3] += 1
                if status != 0:
                    fstate[2] = t
                    return 1 + status
            for i in range(n2):
                acc = 0.0
                for j in range(n_stages):
                    acc += K[j, i] * RK_B[j]
                y_new[i] = y[i] + h * acc
            status = call_rhs(rhs, t + h, y_new, K[n_stages], lam_new, p, spec, spec.size,
                              alpha, beta, buf, row, u)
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
        for e in range(g_prev.size):
            if g_prev[e] > 0.0 and g_new[e] <= 0.0:
                # Bisection on the interpolant (scipy's path uses brentq, xtol 1e-10).
                lo = t
                hi = t_new
                root = t_new
                ok = True
                while ok and hi - lo > 1e-10:
                    mid = 0.5 * (lo + hi)
                    dense_eval(mid, t, h, y, Q, y_tmp)
                    call_rhs(rhs, mid, y_tmp, dy_tmp, lam_tmp, p, spec, spec.size, alpha, beta,
                             buf, row, u)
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
        for e in range(g_prev.size):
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
#: ``entry`` points are called from Python (and cached); ``helper`` functions are
#: compiled once, without a Python wrapper, and called (numba's ``inline="always"``
#: re-types a helper at every call site: it made ``dopri5`` as slow to compile as
#: ``evaluate``, book chapter 10); the ``cfunc`` :func:`rhs_c` (signature
#: :func:`rhs_c_signature`) is called by ``dopri5`` through its address. numba links a
#: callee's code into every caller and optimises it again there, so the call chains
#: are short: only ``evaluate`` and ``rhs_c`` call the generated pieces, each directly.
KERNELS = ((buffer_size, "entry"), (workspace, "helper"), (assemble_loops, "helper"),
           (augmented_matrix, "helper"), (right_side_loops, "helper"), (lu_solve, "helper"),
           (solve_augmented, "helper"), (evaluate, "entry"), (outputs, "entry"),
           (scenario_inputs, "helper"), (controlled_inputs, "helper"), (inputs_at, "entry"),
           (rhs_c, "cfunc"), (rms_norm_scaled, "helper"), (fall_events, "helper"),
           (dense_eval, "helper"), (dopri5, "entry"))


def rk45_tables():
    """``(A, B, C, E, P)`` of scipy's RK45 (Dormand-Prince 5(4), Shampine's interpolant)."""
    from scipy.integrate import RK45
    return (np.ascontiguousarray(RK45.A, dtype=float), np.ascontiguousarray(RK45.B, dtype=float),
            np.ascontiguousarray(RK45.C, dtype=float), np.ascontiguousarray(RK45.E, dtype=float),
            np.ascontiguousarray(RK45.P, dtype=float))

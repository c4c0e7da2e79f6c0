"""Generate Python source for the body-level pieces of a derived model (book section 10.3).

The fast backend (:mod:`scooter.backends.numba_backend`) does not expand
``M = L^T Mhat L`` symbolically. It evaluates the *body-level* pieces, the
stacks ``L = [H; G]``, ``l qd``, ``Mhat``, ``Qhat``, ``Qhat_v`` and the constraint
terms ``C, D = [C_q; B], E = [C_t; 0], Ddot qd, Edot``, with generated
straight-line code, and assembles the reduced matrices numerically, as the
thesis' integration file does. This module writes that straight-line code:

1. collect the non-zero entries of every piece (their *sparsity pattern* is
   fixed by the symbolic model and written out as constant index arrays);
2. eliminate common subexpressions across all pieces at once (``sympy.cse``);
3. print each temporary and each entry as a line of plain Python that numba
   compiles in nopython mode (``math`` functions, array indexing, no objects).

The result is ordinary source text: a backend writes it to a real module file
(so that ``numba.njit(cache=True)`` can cache the compiled code) and adds its
own numerical kernels. Nothing here imports numba.

>>> import sympy as sp
>>> q, qd, t = sp.symbols("q0 q1"), sp.symbols("u0 u1"), sp.Symbol("t")
>>> print(function_source("f", [("out[0]", sp.sin(q[0]) ** 2 + sp.sin(q[0]))],
...                       {"q": q}, ["q", "out"]))
def f(q, out):
    x0 = math.sin(q[0])
    out[0] = x0 + x0*x0
"""
from __future__ import annotations

import hashlib
import math
import re

import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["GENERATOR_VERSION", "PiecePrinter", "function_source", "sparsity", "pieces_source",
           "assembly_source", "right_side_source", "augmented_pattern", "pivot_order",
           "sparse_solve_source"]

#: Bump when the generated text changes, so that cached modules are rebuilt.
GENERATOR_VERSION = "7"

#: Threshold of the static pivots at run time: a pivot smaller than this fraction of
#: the largest entry of its column (in the rows not yet eliminated) is refused and
#: the solve falls back to dense LU with partial pivoting.
SOLVE_TAU_RUN = 0.1
#: Threshold when the pivots are chosen (on sample matrices): stricter than the
#: run-time test, so that states away from the samples keep the static order.
SOLVE_TAU_CHOOSE = 0.3


class PiecePrinter(PythonCodePrinter):
    """Prints sympy expressions as numba-friendly Python.

    ``names`` maps argument symbols to the text that reads them (``q[3]``, ``p[17]``,
    ``t``); everything else prints as :class:`~sympy.printing.pycode.PythonCodePrinter`
    does (``math.sin``, ``math.pi``, ``x**2``). Terms are printed in sympy's own order of
    the arguments (``order="none"``: deterministic, and it skips sorting the terms of
    every sum for display, which the profile of the generation showed as its second cost
    after ``sympy.cse``).
    """

    def __init__(self, names):
        super().__init__({"fully_qualified_modules": True, "standard": "python3",
                          "order": "none"})
        self._names = names

    def _print_Symbol(self, expr):
        name = self._names.get(expr)
        if name is not None:
            return name
        return super()._print_Symbol(expr)

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 3 and base.is_Symbol:
            b = self._print(base)
            return "*".join([b] * int(exp))
        return super()._print_Pow(expr, rational=rational)


def argument_names(arrays):
    """``{symbol: "name[i]"}`` for ``arrays = {"q": [q0, q1, ...], ...}``; scalars map to their name."""
    names = {}
    for name, syms in arrays.items():
        if isinstance(syms, sp.Symbol):
            names[syms] = name
        else:
            for i, s in enumerate(syms):
                names[s] = f"{name}[{i}]"
    return names


def function_source(fname, targets, arrays, signature, doc=None, prefix="x", preload=False):
    """Source of ``def fname(*signature)`` that assigns each ``(target, expr)`` of ``targets``.

    Common subexpressions of all the expressions are computed once, in
    temporaries ``x0, x1, ...`` (``prefix``). ``arrays`` names the argument
    symbols (see :func:`argument_names`). With ``preload=True`` every argument
    entry used (``q[3]``) is read once into a local (``_q_3``) at the top, and
    ``math.sin`` is called as ``_m_sin`` (imported by :func:`math_imports`):
    fewer statements for numba to type and lower, the same arithmetic (the
    cold start of book chapter 10, *The benchmark*).
    """
    names = argument_names(arrays)
    printer = PiecePrinter(names)
    exprs = [sp.sympify(e) for _, e in targets]
    taken = set(names).union(*(e.free_symbols for e in exprs))
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix, exclude=taken),
                            order="none")
    lines = [f"def {fname}({', '.join(signature)}):"]
    if doc:
        lines.append(f'    """{doc}"""')
    for sym, expr in temps:
        lines.append(f"    {printer.doprint(sym)} = {printer.doprint(expr)}")
    for (target, _), expr in zip(targets, reduced):
        lines.append(f"    {target} = {printer.doprint(expr)}")
    if len(lines) == 1 + bool(doc):
        lines.append("    pass")
    if preload:
        lines = _preloaded(lines, 1 + bool(doc), list(arrays))
    return "\n".join(lines)


_ENTRY = re.compile(r"\b([A-Za-z_]\w*)\[(\d+)\]")
_MATH = re.compile(r"\bmath\.(\w+)\(")


def _preloaded(lines, head, names):
    """``lines`` with the argument entries read once and ``math.f(`` as ``_m_f(``."""
    body = "\n".join(lines[head:])
    used = sorted({(a, int(i)) for a, i in _ENTRY.findall(body) if a in names})
    body = _ENTRY.sub(lambda m: f"_{m[1]}_{m[2]}" if m[1] in names else m[0], body)
    body = _MATH.sub(r"_m_\1(", body)
    loads = [f"    _{a}_{i} = {a}[{i}]" for a, i in used]
    return lines[:head] + loads + body.split("\n")


def math_imports(source):
    """``from math import f as _m_f`` lines for the ``_m_f(`` calls in ``source``."""
    used = sorted(set(re.findall(r"\b_m_(\w+)\(", source)))
    return "".join(f"from math import {f} as _m_{f}\n" for f in used)


def sparsity(matrix):
    """``(rowptr, cols)``: the non-zero pattern of a sympy matrix in compressed-row form."""
    rowptr, cols = [0], []
    for i in range(matrix.rows):
        for j in range(matrix.cols):
            if matrix[i, j] != 0:
                cols.append(j)
        rowptr.append(len(cols))
    return rowptr, cols


def _entries(name, matrix, row_offset=0, vector=False):
    """``[("name[i, j]", expr), ...]`` for the non-zero entries of a matrix.

    With ``vector=True`` the matrix is a column and the target a 1-D array: ``name[i]``.
    """
    out = []
    matrix = sp.Matrix(matrix)
    for i in range(matrix.rows):
        for j in range(matrix.cols):
            e = matrix[i, j]
            if e != 0:
                index = f"{row_offset + i}" if vector else f"{row_offset + i}, {j}"
                out.append((f"{name}[{index}]", e))
    return out


def augmented_pattern(model):
    """Structural non-zeros of ``[[M, D^T], [D, 0]]`` as an ``(n + m) x (n + m)`` bool array.

    ``M``'s pattern follows from those of ``L`` and ``Mhat`` (the entries the
    assembly kernel writes); ``D = [C_q; B]`` from its symbolic entries.
    """
    n = len(model.q)
    D = sp.Matrix.vstack(sp.Matrix(model.Cq), sp.Matrix(model.B))
    m = D.rows
    rowptr, cols = sparsity(model.L)
    lrows = [cols[rowptr[i]:rowptr[i + 1]] for i in range(model.L.rows)]
    P = np.zeros((n + m, n + m), dtype=bool)
    for i in range(model.Mhat.rows):
        for j in range(model.Mhat.cols):
            if model.Mhat[i, j] != 0:
                for a in lrows[i]:
                    for c in lrows[j]:
                        P[a, c] = True
    for i in range(m):
        for j in range(n):
            if D[i, j] != 0:
                P[n + i, j] = P[j, n + i] = True
    return P


def _reference_state(model):
    """An upright reference ``q``: the model's :class:`~scooter.toolkit.system.ModelData` reference, else 0."""
    names = [str(s) for s in model.q]
    q = np.zeros(len(names))
    data = getattr(model, "data", None)
    for name, value in (data.reference.items() if data is not None else ()):
        if name in names:
            q[names.index(name)] = value
    return q


def _sample_parameters(model):
    """The model's default parameter values, or ones when it hands down none."""
    data = getattr(model, "data", None)
    if data is not None and len(data.parameter_values) == len(model.parameters):
        return np.array(data.parameter_values, dtype=float)
    return np.ones(len(model.parameters))


def _sample_matrices(model, dyn_source, seed=20240611):
    """Numerical augmented matrices at the reference state and pseudo-random states around it.

    ``dyn_source`` (the text of ``eval_dynamics``) is run as plain Python with the
    model's default parameters. The reference state keeps the entries that vanish when
    upright at zero, so that no pivot is chosen among them. Singular or
    non-finite samples are left out.
    """
    namespace = {"math": math, "np": np}
    exec(math_imports(dyn_source) + dyn_source, namespace)  # noqa: S102 (our own text)
    f = namespace["eval_dynamics"]
    n, nb6, nu = len(model.q), model.L.rows, len(model.inputs)
    mh = len(model.holonomic_names)
    m = mh + len(model.nonholonomic_names)
    p = _sample_parameters(model)
    q_ref = _reference_state(model)
    rng = np.random.default_rng(seed)
    out = []
    for scale in (0.0, 0.01, 0.1, 0.1, 0.3, 0.3, 1.0):
        q, qd = q_ref + rng.normal(scale=scale, size=n), rng.normal(size=n)
        u = rng.normal(size=nu)
        L, Mhat = np.zeros((nb6, n)), np.zeros((nb6, nb6))
        D = np.zeros((m, n))
        v = [np.zeros(nb6) for _ in range(3)] + [np.zeros(mh)] + [np.zeros(m) for _ in range(3)]
        with np.errstate(all="ignore"):
            try:
                f(0.0, q, qd, p, u, L, v[0], Mhat, v[1], v[2], v[3], D, v[4], v[5], v[6])
            except (ValueError, ZeroDivisionError, OverflowError):
                continue
            A = np.zeros((n + m, n + m))
            A[:n, :n] = L.T @ Mhat @ L
            A[:n, n:] = D.T
            A[n:, :n] = D
            if np.all(np.isfinite(A)) and np.linalg.cond(A) < 1e12:
                out.append(A)
    if not out:  # nothing usable: the pattern alone decides (ones everywhere)
        out.append(np.ones((n + m, n + m)))
    return np.array(out)


def pivot_order(pattern, samples, tau=SOLVE_TAU_CHOOSE):
    """A static pivot sequence ``[(row, col), ...]`` for sparse LU of the pattern.

    Markowitz order (fewest updates first) among the entries that pass the
    threshold test ``|a_rc| >= tau max_r' |a_r'c|`` (rows not yet eliminated) in
    every sample; ties go to the larger worst-case ratio. Returns the order and
    the pattern with its fill-in.
    """
    P = pattern.copy()
    S = samples.copy()
    n = P.shape[0]
    rows, cols = list(range(n)), list(range(n))
    order = []
    for _ in range(n):
        R, C = np.array(rows), np.array(cols)
        sub = P[np.ix_(R, C)]
        vals = np.abs(S[:, R][:, :, C])
        colmax = vals.max(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(colmax[:, None, :] > 0, vals / colmax[:, None, :], 0.0).min(axis=0)
        ratio[~sub] = 0.0
        cost = np.outer(sub.sum(axis=1) - 1, sub.sum(axis=0) - 1).astype(float)
        ok = ratio >= tau
        if not ok.any():
            ok = ratio >= ratio.max()
        key = np.where(ok, cost - ratio * 1e-3, np.inf)
        a, b = np.unravel_index(np.argmin(key), key.shape)
        i, j = int(R[a]), int(C[b])
        order.append((i, j))
        rows.remove(i)
        cols.remove(j)
        for r in rows:
            if P[r, j]:
                piv = S[:, i, j]
                safe = np.where(piv != 0, piv, 1.0)
                lr = np.where(piv != 0, S[:, r, j] / safe, 0.0)
                for c in cols:
                    if P[i, c]:
                        P[r, c] = True
                        S[:, r, c] -= lr * S[:, i, c]
    return order, P


def sparse_solve_source(model, order, pattern, tau=SOLVE_TAU_RUN):
    """Source of ``sparse_solve(Mq, D, b)``: LU with the static ``order``, written out.

    Reads ``A = [[Mq, D^T], [D, 0]]`` straight from ``Mq`` and ``D``, solves
    ``A x = b`` and writes ``x`` into ``b``. Every pivot is checked against the
    other entries of its column: when it is zero or smaller than ``tau`` times
    their largest magnitude, the function returns False at once (``b`` is then
    untouched) and the caller solves with partial pivoting instead.
    """
    n = len(model.q)
    size = pattern.shape[0]
    P = pattern.copy()
    lines = ["def sparse_solve(Mq, D, b):",
             '    """Solve [[Mq, D^T], [D, 0]] x = b in a static pivot order; False: refused."""']

    def a(r, c):
        return f"a{r}_{c}"

    for r in range(size):
        for c in range(size):
            if pattern[r, c]:
                if r < n and c < n:
                    src = f"Mq[{r}, {c}]"
                elif r < n:
                    src = f"D[{c - n}, {r}]"
                elif c < n:
                    src = f"D[{r - n}, {c}]"
                else:
                    src = "0.0"
                lines.append(f"    {a(r, c)} = {src}")
    for r in range(size):
        lines.append(f"    b{r} = b[{r}]")
    rows, cols = set(range(size)), set(range(size))
    steps = []
    for k, (i, j) in enumerate(order):
        rows.discard(i)
        cols.discard(j)
        R = [r for r in sorted(rows) if P[r, j]]
        C = [c for c in sorted(cols) if P[i, c]]
        steps.append((i, j, C))
        if R:
            lines.append(f"    m = abs({a(R[0], j)})")
            for r in R[1:]:
                lines.append(f"    m = max(m, abs({a(r, j)}))")
            lines.append(f"    if {a(i, j)} == 0.0 or abs({a(i, j)}) < {tau!r} * m:")
        else:
            lines.append(f"    if {a(i, j)} == 0.0:")
        lines.append("        return False")
        if R:
            lines.append(f"    inv = 1.0 / {a(i, j)}")
        for r in R:
            lines.append(f"    lik = {a(r, j)} * inv")
            for c in C:
                if P[r, c]:
                    lines.append(f"    {a(r, c)} = {a(r, c)} - lik * {a(i, c)}")
                else:
                    P[r, c] = True
                    lines.append(f"    {a(r, c)} = -lik * {a(i, c)}")
            lines.append(f"    b{r} = b{r} - lik * b{i}")
    for i, j, C in reversed(steps):
        terms = "".join(f" - {a(i, c)} * x{c}" for c in C)
        lines.append(f"    x{j} = (b{i}{terms}) / {a(i, j)}")
    for j in range(size):
        lines.append(f"    b[{j}] = x{j}")
    lines.append("    return True")
    return "\n".join(lines)


def assembly_source(rowptr, cols, mhat_i, mhat_j, n, nb6):
    """Source of ``assemble(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f)``, the assembly written out.

    ``M = L^T Mhat L`` and ``f = L^T r`` with ``r = Qhat + Qhat_v - Mhat l qd``
    (book section 3.3), over the non-zeros of ``L`` (``rowptr, cols``: compressed
    rows) and of ``Mhat`` (``mhat_i, mhat_j``). It performs the operations of the
    loops of :func:`scooter.backends.numba_kernels.assemble_loops` in the same
    order, so both give the same bits; written out, the index arithmetic and the
    loop control are gone. The entries of ``Mq`` that no term reaches are not
    written (zero, as the caller arranges once).
    """
    rows = [list(cols[rowptr[i]:rowptr[i + 1]]) for i in range(nb6)]
    lines = ["def assemble(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f):",
             '    """M = L^T Mhat L and f = L^T (Qhat + Qhat_v - Mhat lqd), entry by entry."""']
    r_terms = {k: [] for k in range(nb6)}
    m_terms = {}
    for e, (i, j) in enumerate(zip(mhat_i, mhat_j)):
        r_terms[i].append(f" - Mhat[{i}, {j}] * lqd[{j}]")
        for a in rows[i]:
            w = f"w{e}_{a}"
            lines.append(f"    {w} = Mhat[{i}, {j}] * L[{i}, {a}]")
            for c in rows[j]:
                m_terms.setdefault((a, c), []).append(f" + {w} * L[{j}, {c}]")
    for k in range(nb6):
        lines.append(f"    r{k} = Qhat[{k}] + Qhat_v[{k}]{''.join(r_terms[k])}")
        lines.append(f"    r[{k}] = r{k}")
    for (a, c) in sorted(m_terms):
        lines.append(f"    Mq[{a}, {c}] = 0.0{''.join(m_terms[(a, c)])}")
    f_terms = {a: [] for a in range(n)}
    for k in range(nb6):
        for a in rows[k]:
            f_terms[a].append(f" + L[{k}, {a}] * r{k}")
    for a in range(n):
        lines.append(f"    f[{a}] = 0.0{''.join(f_terms[a])}")
    return "\n".join(lines)


def right_side_source(d_rows, n, mh):
    """Source of ``right_side(qd, alpha, beta, C, D, E, Ddot_qd, Edot, f, b)``: ``b = [f; gamma]``.

    ``gamma = -Ddot qd - Edot - 2 alpha (D qd + E) - beta^2 [C; 0]`` (book section 5.3),
    ``D qd`` over the non-zeros of each row of ``D`` (``d_rows[i]``: its columns), in
    the order of the loop of :func:`scooter.backends.numba_kernels.right_side_loops`
    (which also adds the structural zeros: ``v + 0.0 * qd[j]`` is ``v``).
    """
    lines = ["def right_side(qd, alpha, beta, C, D, E, Ddot_qd, Edot, f, b):",
             '    """b = [f; gamma], gamma = -Ddot qd - Edot - 2 alpha (D qd + E)'
             ' - beta^2 [C; 0]."""']
    for i in range(n):
        lines.append(f"    b[{i}] = f[{i}]")
    for i, cols in enumerate(d_rows):
        terms = "".join(f" + D[{i}, {j}] * qd[{j}]" for j in cols)
        lines.append(f"    v{i} = E[{i}]{terms}")
        hol = f" - beta * beta * C[{i}]" if i < mh else ""
        lines.append(f"    b[{n + i}] = -Ddot_qd[{i}] - Edot[{i}] - 2.0 * alpha * v{i}{hol}")
    return "\n".join(lines)


def pieces_source(model):
    """Source text of the generated part of a fast-backend module for ``model``.

    Defines the constants ``N, MH, M, NB6, NBODIES, NPOINTS`` (sizes), the
    patterns ``L_ROWPTR, L_COLS`` (non-zeros of ``L``, compressed rows),
    ``MHAT_I, MHAT_J`` (non-zeros of ``Mhat``), and two functions (not yet
    decorated):

    * ``eval_dynamics(t, q, qd, p, u, L, lqd, Mhat, Qhat, Qhat_v, C, D, E, Ddot_qd, Edot)``
      writes the non-zero entries of the body-level pieces into the given arrays
      (zero elsewhere, which the caller arranges once);
    * ``eval_outputs(q, p, positions, rotations, points, potential)`` writes the
      CG positions (k x 3), the rotation matrices (k x 3 x 3), the named points
      (npoints x 3) and the potential energy (``potential[0]``);
    * ``sparse_solve(Mq, D, b)`` solves the augmented system by sparse LU in a
      static pivot order (chosen by :func:`pivot_order` on sample matrices at
      pseudo-random states), written out entry by entry; it refuses (returns
      False) when a pivot fails the threshold test at run time;
    * ``assemble(L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f)`` assembles ``M`` and ``f``
      from the body-level pieces (:func:`assembly_source`);
    * ``right_side(qd, alpha, beta, C, D, E, Ddot_qd, Edot, f, b)`` the augmented
      system's right-hand side with the Baumgarte terms (:func:`right_side_source`).

    Returns ``(source, digest)`` with ``digest`` the SHA-256 of the text.
    """
    q, qd, t = model.q, model.qd, model.t
    arrays = {"q": q, "qd": qd, "t": t, "p": model.parameters, "u": model.inputs}
    n, mh = len(q), len(model.holonomic_names)
    m = mh + len(model.nonholonomic_names)
    nb6 = model.L.rows
    k = len(model.body_names)
    targets = []
    targets += _entries("L", model.L)
    targets += _entries("lqd", model.lqd, vector=True)
    targets += _entries("Mhat", model.Mhat)
    targets += _entries("Qhat", model.Qhat, vector=True)
    targets += _entries("Qhat_v", model.Qhat_v, vector=True)
    targets += _entries("C", model.C, vector=True)
    targets += _entries("D", model.Cq)
    targets += _entries("D", model.B, row_offset=mh)
    targets += _entries("E", model.Ct, vector=True)
    targets += _entries("Ddot_qd", model.Ddot_qd, vector=True)
    targets += _entries("Edot", model.Edot, vector=True)
    order = ", ".join(map(str, q))
    doc_dyn = (f"Body-level pieces of model {model.name!r} at (t, q, qd, p, u).\n\n"
               f"    q = [{order}] (speeds qd in the same order),\n"
               f"    p = [{', '.join(map(str, model.parameters))}],\n"
               f"    u = [{', '.join(map(str, model.inputs))}].\n"
               "    Writes the non-zero entries of L, lqd, Mhat, Qhat, Qhat_v, C, D = [Cq; B],\n"
               "    E = [Ct; 0], Ddot_qd, Edot; the other entries are left untouched.\n    ")
    sig_dyn = ["t", "q", "qd", "p", "u", "L", "lqd", "Mhat", "Qhat", "Qhat_v", "C", "D", "E",
               "Ddot_qd", "Edot"]
    dyn = function_source("eval_dynamics", targets, arrays, sig_dyn, doc_dyn, preload=True)

    out_targets = []
    out_targets += _entries("positions", model.positions)
    for b, A in enumerate(model.rotations):
        for i in range(3):
            for j in range(3):
                if A[i, j] != 0:
                    out_targets.append((f"rotations[{b}, {i}, {j}]", A[i, j]))
    pts = list(model.points.values())
    if pts:
        out_targets += _entries("points", sp.Matrix.vstack(*[sp.Matrix(v).T for v in pts]))
    out_targets.append(("potential[0]", model.potential))
    doc_out = ("CG positions (k, 3), rotations (k, 3, 3), named points (npoints, 3) in the order\n"
               f"    {list(model.points)}, and the potential energy (potential[0]) at (q, p).\n    ")
    outs = function_source("eval_outputs", out_targets, {"q": q, "p": model.parameters},
                           ["q", "p", "positions", "rotations", "points", "potential"], doc_out,
                           prefix="y", preload=True)
    rowptr, cols = sparsity(model.L)
    mi, mj = [], []
    for i in range(model.Mhat.rows):
        for j in range(model.Mhat.cols):
            if model.Mhat[i, j] != 0:
                mi.append(i)
                mj.append(j)
    consts = "\n".join([
        f"N = {n}  # coordinates",
        f"MH = {mh}  # holonomic constraints",
        f"M = {m}  # constraints",
        f"NB6 = {nb6}  # rows of L (6 per body)",
        f"NBODIES = {k}",
        f"NPOINTS = {len(pts)}",
        f"NP = {len(model.parameters)}  # parameters",
        f"NU = {len(model.inputs)}  # inputs",
        f"L_ROWPTR = np.array({rowptr}, dtype=np.int64)",
        f"L_COLS = np.array({cols}, dtype=np.int64)",
        f"MHAT_I = np.array({mi}, dtype=np.int64)",
        f"MHAT_J = np.array({mj}, dtype=np.int64)",
    ])
    pattern = augmented_pattern(model)
    order, _fill = pivot_order(pattern, _sample_matrices(model, dyn))
    solve = sparse_solve_source(model, order, pattern)
    assemble = assembly_source(rowptr, cols, mi, mj, n, nb6)
    d_rows = [[int(j) for j in np.flatnonzero(row[:n])] for row in pattern[n:]]   # D's
    right = right_side_source(d_rows, n, mh)
    source = (math_imports(dyn + outs) + "\n" + consts + "\n\n\n"
              + "\n\n\n".join([dyn, outs, assemble, right, solve]) + "\n")
    return source, hashlib.sha256(source.encode()).hexdigest()


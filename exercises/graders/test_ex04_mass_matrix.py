"""Grader for exercise 4: Mhat, L and the reduced mass matrix of a double pendulum."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import array, check, close, exercise, fd_jacobian, rotation_log_rate, skew

ex = exercise("ex04_mass_matrix")
E = np.eye(3)
m1, m2, l1, l2 = 1.3, 0.8, 0.9, 0.6
I1 = np.array([[0.05, 0.0, 0.01], [0.0, 0.09, 0.0], [0.01, 0.0, 0.04]])
I2 = np.array([[0.02, 0.0, -0.005], [0.0, 0.03, 0.0], [-0.005, 0.0, 0.015]])
CONFIGS = [np.array([0.3, -0.7]), np.array([-1.1, 2.0]), np.array([2.6, 0.4])]


def Ry(a):
    return expm(a * skew(E[1]))


def positions(q):
    A1, A2 = Ry(q[0]), Ry(q[0]) @ Ry(q[1])
    return np.r_[A1 @ [0, 0, -l1 / 2], A1 @ [0, 0, -l1] + A2 @ [0, 0, -l2 / 2]]


def rotations(q):
    return Ry(q[0]), Ry(q[0]) @ Ry(q[1])


def L_reference(q, h=1e-5):
    H = fd_jacobian(positions, q)
    G = np.zeros((6, 2))
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = h
        for i, (Am, Ap) in enumerate(zip(rotations(q - dq), rotations(q + dq))):
            G[3 * i:3 * i + 3, j] = rotation_log_rate(Am, Ap, 2 * h)
    return np.vstack([H, G])


def M_textbook(q):
    """Double pendulum with bars: centres at l1/2 and l2/2, inertia about y through the centre."""
    c2 = np.cos(q[1])
    J1, J2 = I1[1, 1], I2[1, 1]
    M11 = J1 + m1 * l1**2 / 4 + J2 + m2 * (l1**2 + l2**2 / 4 + l1 * l2 * c2)
    M12 = J2 + m2 * (l2**2 / 4 + l1 * l2 / 2 * c2)
    M22 = J2 + m2 * l2**2 / 4
    return np.array([[M11, M12], [M12, M22]])


BLOCK_NAMES = ("m1 I3", "m2 I3", "I1", "I2")   # the blocks of Mhat, and of L: H1, H2, G1, G2
ROW_NAMES = ("H1", "H2", "G1", "G2")


def mhat_blocks():
    return [m1 * E, m2 * E, I1, I2]


def block_order(M):
    """The order of the four diagonal blocks of Mhat (indices into BLOCK_NAMES), or a message."""
    M = array(M, (12, 12), "Mhat(m1, m2, I1, I2)")
    off = M.copy()
    for k in range(4):
        off[3 * k:3 * k + 3, 3 * k:3 * k + 3] = 0
    bad = np.argwhere(np.abs(off) > 1e-12)
    check(len(bad) == 0, f"Mhat must be block diagonal (four 3x3 blocks), but entry "
                         f"[{bad[0][0] if len(bad) else 0}, {bad[0][1] if len(bad) else 0}] off the "
                         "diagonal blocks is not zero")
    order = []
    for k in range(4):
        block = M[3 * k:3 * k + 3, 3 * k:3 * k + 3]
        match = [j for j, ref in enumerate(mhat_blocks()) if np.allclose(block, ref, rtol=1e-12, atol=1e-14)]
        check(match, f"diagonal block {k} of Mhat (rows {3 * k}-{3 * k + 2}) is none of m1 I3, m2 I3, "
                     "I1, I2: each block is a mass times the identity or an inertia tensor as given")
        order.append(match[0])
    check(sorted(order) == [0, 1, 2, 3], "Mhat must hold each of m1 I3, m2 I3, I1, I2 exactly once, "
                                         f"but its blocks are {', '.join(BLOCK_NAMES[j] for j in order)}")
    return order


@pytest.mark.points(2)
def test_Mhat_block_structure():
    """Mhat = blockdiag(m1 I3, m2 I3, I1, I2) (any order of the blocks, the same as the rows of L)."""
    block_order(ex.Mhat(m1, m2, I1, I2))


@pytest.mark.points(3)
def test_L_by_finite_differences():
    """L stacks H1, H2, G1, G2 (in the order of Mhat's blocks), checked by finite differences."""
    try:
        order = block_order(ex.Mhat(m1, m2, I1, I2))
    except AssertionError:
        order = [0, 1, 2, 3]  # Mhat is tested on its own: here, use the statement's order
    for q in CONFIGS:
        L = array(ex.L_matrix(q, l1, l2), (12, 2), f"L_matrix({q})")
        ref = L_reference(q)
        for k, j in enumerate(order):
            what = (f"rows {3 * k}-{3 * k + 2} of L at q = {q} ({ROW_NAMES[j]}, to go with the "
                    f"block {BLOCK_NAMES[j]} of your Mhat)")
            hint = ("H_i = d r_i / d q; r2 depends on theta1 through both bars" if j < 2 else
                    "G_i maps the rates to the bar's angular velocity in its local axes; "
                    "bar 2 turns with theta1 + theta2 about y")
            close(L[3 * k:3 * k + 3], ref[3 * j:3 * j + 3], what, rtol=1e-6, atol=1e-7, hint=hint)


@pytest.mark.points(1)
def test_reduced_symmetric_positive_definite():
    """M is symmetric and positive definite."""
    for q in CONFIGS:
        M = array(ex.reduced_mass_matrix(q, m1, m2, I1, I2, l1, l2), (2, 2), "reduced_mass_matrix")
        close(M, M.T, f"M - M^T at q = {q}", atol=1e-12, reveal=True, hint="L^T Mhat L is symmetric when Mhat is")
        check(np.all(np.linalg.eigvalsh(M) > 0), f"M at q = {q} is not positive definite: eigenvalues "
                                                 f"{np.linalg.eigvalsh(M)}")


@pytest.mark.points(2)
def test_reduced_matches_textbook():
    """M equals the textbook mass matrix of a double pendulum of two bars."""
    for q in CONFIGS:
        close(ex.reduced_mass_matrix(q, m1, m2, I1, I2, l1, l2), M_textbook(q), f"M at q = {q}", rtol=1e-9,
              hint="M = L^T Mhat L with the local inertia tensors: only I_yy contributes to this planar motion")


@pytest.mark.points(1)
def test_kinetic_energy():
    """1/2 qd^T M qd equals the sum of 1/2 m v^2 + 1/2 w^T I w over the bodies."""
    q, qd = CONFIGS[1], np.array([1.7, -0.9])
    M = array(ex.reduced_mass_matrix(q, m1, m2, I1, I2, l1, l2), (2, 2), "reduced_mass_matrix")
    L = L_reference(q)
    v, w = L[:6] @ qd, L[6:] @ qd
    T = 0.5 * (m1 * v[:3] @ v[:3] + m2 * v[3:] @ v[3:] + w[:3] @ I1 @ w[:3] + w[3:] @ I2 @ w[3:])
    close(0.5 * qd @ M @ qd, T, "kinetic energy 1/2 qd^T M qd", rtol=1e-6)

r"""Exercise 2: angular velocity from a rotation matrix (chapter 2, kinematics).

The angular velocity of a body follows from its rotation matrix :math:`A(t)` and its time
derivative. :math:`A^T \dot A` is skew-symmetric; its three independent entries are the local
(body-frame) components of the angular velocity:

.. math::

   W = A^T \dot A = \begin{bmatrix} 0 & -\omega_z & \omega_y \\ \omega_z & 0 & -\omega_x \\
                                      -\omega_y & \omega_x & 0 \end{bmatrix},
   \qquad \omega = (W_{21}, W_{02}, W_{10})

(0-based indices), as in chapter 2: :math:`\omega` always means the local components. The global
components are :math:`A\,\omega`, which is also the vector of :math:`\dot A A^T`. For the Euler angles of the platform,
:math:`A = R_z(\psi) R_y(\theta) R_x(\phi)`, the local angular velocity is linear in the angle
rates, :math:`\omega = G(\psi, \theta, \phi)\,(\dot\psi, \dot\theta, \dot\phi)`.

Tasks
-----
1. ``vee(W)``: the vector :math:`(W_{21}, W_{02}, W_{10})` of a (3, 3) skew matrix, shape (3,).
2. ``local_angular_velocity(A, Adot)``: :math:`\omega` (rad/s, shape (3,)) from
   :math:`A` and :math:`\dot A` (both (3, 3)).
3. ``global_angular_velocity(A, Adot)``: :math:`A\,\omega`, shape (3,).
4. ``euler_zyx_rate_matrix(psi, theta, phi)``: the (3, 3) matrix :math:`G` whose columns
   multiply :math:`\dot\psi, \dot\theta, \dot\phi` (rad).

``Rx``, ``Ry``, ``Rz`` and ``zyx`` (exercise 1) are given below.

What the graders check: the index convention; a body spinning at a constant rate; agreement with
the matrix logarithm :math:`\log(A(t-h)^T A(t+h)) / 2h` along a tumbling motion; :math:`G` by
finite differences of the Euler-angle rotation.
"""
import numpy as np

__all__ = ["vee", "local_angular_velocity", "global_angular_velocity", "euler_zyx_rate_matrix"]


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def zyx(psi, theta, phi):
    return Rz(psi) @ Ry(theta) @ Rx(phi)


def vee(W):
    """The vector (W[2, 1], W[0, 2], W[1, 0]) of a skew-symmetric (3, 3) matrix, shape (3,)."""
    # BEGIN SOLUTION
    # HINT: the statement names the three entries of W that hold x, y and z (0-based indices).
    W = np.asarray(W, dtype=float)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])
    # END SOLUTION


def local_angular_velocity(A, Adot):
    """Local angular velocity (3,) from A and dA/dt (both (3, 3))."""
    # BEGIN SOLUTION
    # HINT: form W = A^T dA/dt (A.T @ Adot) and take its vector with vee.
    return vee(np.asarray(A).T @ np.asarray(Adot))
    # END SOLUTION


def global_angular_velocity(A, Adot):
    """Global angular velocity (3,) from A and dA/dt (both (3, 3))."""
    # BEGIN SOLUTION
    # HINT: rotate the local angular velocity into global components with A.
    return np.asarray(A) @ local_angular_velocity(A, Adot)
    # END SOLUTION


def euler_zyx_rate_matrix(psi, theta, phi):
    """(3, 3) G with local angular velocity = G @ (psidot, thetadot, phidot) for A = Rz Ry Rx."""
    # BEGIN SOLUTION
    # HINT: psidot turns about the global z axis, thetadot about the y axis after Rz, phidot about
    # HINT: the local x axis; express each axis in local components (e.g. Rx(phi).T @ Ry(theta).T @ ez).
    ex, ey, ez = np.eye(3)
    return np.column_stack([Rx(phi).T @ Ry(theta).T @ ez, Rx(phi).T @ ey, ex])
    # END SOLUTION

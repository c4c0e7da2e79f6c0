"""The matrix pencil method: exponents fitted to sampled signals (book section 9.4)."""
from __future__ import annotations

import numpy as np

__all__ = ["matrix_pencil"]


def matrix_pencil(signals, dt, order, pencil=None):
    """Fit ``y_j(t_k) = sum_i a_ji exp(s_i t_k)`` to uniformly sampled signals (book section 9.4).

    The matrix pencil method (Hua and Sarkar 1990): the Hankel matrices of the
    signals (each scaled to unit RMS, stacked), truncated to ``order`` singular
    vectors ``V``; the ``z_i = exp(s_i dt)`` are the eigenvalues of
    ``pinv(V[:-1]) V[1:]``, the amplitudes then follow by least squares. For a
    noise-free sum of ``order`` exponentials the fit is exact.

    Parameters
    ----------
    signals : array (m, N) or (N,)
        Samples at ``t_k = k dt``.
    dt : float
        Sampling interval (s).
    order : int
        Number of exponentials.
    pencil : int, optional
        Pencil parameter ``L`` (default ``N // 2``).

    Returns
    -------
    s : array (order,), complex
        The exponents (1/s), sorted by decreasing imaginary part.
    amplitudes : array (m, order), complex
        ``a_ji`` at ``t = 0`` of the samples, in the signals' own units.

    >>> t = np.arange(200) * 0.01
    >>> y = np.exp(-2 * t) * np.cos(30 * t)
    >>> s, _ = matrix_pencil(y, 0.01, 2)
    >>> np.round(s, 9)
    array([-2.+30.j, -2.-30.j])
    """
    Y = np.atleast_2d(np.asarray(signals, dtype=float))
    m, N = Y.shape
    L = int(pencil or N // 2)
    if not 1 <= order <= min(L, N - L):
        raise ValueError(f"order must be between 1 and {min(L, N - L)} for {N} samples, "
                         f"got {order}")
    rms = np.sqrt(np.mean(Y**2, axis=1, keepdims=True)) + 1e-300
    H = np.vstack([np.lib.stride_tricks.sliding_window_view(y, L + 1) for y in Y / rms])
    _, _, Vh = np.linalg.svd(H, full_matrices=False)
    V = Vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    s = np.log(z.astype(complex)) / dt
    s = s[np.argsort(-s.imag, kind="stable")]
    Z = np.exp(np.outer(np.arange(N) * dt, s))
    amp = np.linalg.lstsq(Z, Y.T.astype(complex), rcond=None)[0].T
    return s, amp

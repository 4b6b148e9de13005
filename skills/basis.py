"""Phase variable and radial basis functions shared by DMP and AL-DMP.

The canonical system (A.40) / (3.32) has the closed-form solution
``x = exp(-alpha_x * u)``, where ``u`` is normalised time ``t / tau`` (DMP) or normalised
arc length ``s / L`` (AL-DMP, 3.33). Gaussian kernels (A.41) have centres equally spaced in
normalised time, ``c_i = exp(-alpha_x (i - 1) / (N - 1))`` (3.46), and widths
``h_i = 2 / (c_{i+1} - c_i)^2`` with ``h_N = h_{N-1}`` (3.47).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def basis_centres(n_basis: int, alpha_x: float) -> FloatArray:
    """Centres ``c_i`` of ``n_basis`` Gaussians in phase (3.46), shape (n_basis,)."""
    if n_basis == 1:
        return np.ones(1)
    return np.exp(-alpha_x * np.arange(n_basis) / (n_basis - 1))


def basis_widths(centres: FloatArray) -> FloatArray:
    """Widths ``h_i = 2 / (c_{i+1} - c_i)^2``, last width repeated (3.47), shape (n_basis,)."""
    if centres.size == 1:
        return np.ones(1)
    h = 2.0 / np.diff(centres) ** 2
    return np.append(h, h[-1])


def normalised_activations(x: FloatArray, centres: FloatArray, widths: FloatArray) -> FloatArray:
    """Regressor ``Psi_i(x) x / sum_j Psi_j(x)`` of the forcing term (A.41, 3.43).

    Parameters
    ----------
    x : ndarray, shape (K,)
        Phase values in (0, 1].
    centres, widths : ndarray, shape (N,)
        Basis parameters from :func:`basis_centres` and :func:`basis_widths`.

    Returns
    -------
    ndarray, shape (K, N)
        Row k holds the N regressors at ``x[k]``; the forcing term is ``rows @ weights``.
    """
    d2 = (x[:, None] - centres[None, :]) ** 2
    # Subtract the smallest exponent per row before exp: the normalisation cancels it and no
    # row underflows to 0/0 far from every centre.
    e = widths[None, :] * d2
    psi = np.exp(-(e - e.min(axis=1, keepdims=True)))
    return psi * (x / psi.sum(axis=1))[:, None]


class RBFBasis:
    """A fixed set of N phase kernels, with cached parameters.

    Parameters
    ----------
    n_basis : int
        Number of kernels N.
    alpha_x : float
        Phase decay constant.
    """

    def __init__(self, n_basis: int, alpha_x: float) -> None:
        self.n_basis = n_basis
        self.alpha_x = alpha_x
        self.centres = basis_centres(n_basis, alpha_x)
        self.widths = basis_widths(self.centres)

    def design(self, x: FloatArray) -> FloatArray:
        """Regressor matrix at phases ``x`` (K,), shape (K, N); see (3.43)."""
        return normalised_activations(x, self.centres, self.widths)

    def row(self, x: float) -> FloatArray:
        """Regressor row at one phase value, shape (N,); the fast path of a control step."""
        e = self.widths * (x - self.centres) ** 2
        psi = np.exp(-(e - e.min()))
        return psi * (x / psi.sum())

r"""The damped right pseudo-inverse of a Jacobian (damped least squares).

.. math::  J^+ = J^T (J J^T + \lambda^2 I)^{-1}, \qquad
           (J^T)^+ = (J J^T + \lambda^2 I)^{-1} J ,

for a (m, n) Jacobian ``J`` of full row rank m <= n away from singularities; the damping
``λ² > 0`` keeps ``J J^T + λ² I`` positive definite (and the step bounded) at them. Every use
in the library goes through :func:`damped_gram_solve` (NumPy's LAPACK solve, as each of them did
before: the same bits), and the compiled one
(:func:`mpic.control.step_kernels.brake_along_normal_kernel`, a Cholesky factorisation without
allocation) takes :data:`DAMPING` from here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DAMPING", "damped_gram_solve", "damped_pinv"]

#: The library's λ² [m², or the Jacobian's units squared]: small against J J^T's entries
#: (~0.1-1 m² for an arm's reach) so that J⁺ is the pseudo-inverse to ~1e-6 relative away from
#: singularities.
DAMPING = 1e-6


def damped_gram_solve(J: np.ndarray, b: np.ndarray, damping: float = DAMPING) -> np.ndarray:
    """``(J J^T + damping I)^-1 b``: ``J`` (m, n), ``b`` (m,) or (m, k); ``damping`` = λ² > 0.
    ``(J^T)^+ = damped_gram_solve(J, J)``."""
    return np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), b)


def damped_pinv(J: np.ndarray, b: np.ndarray | None = None,
                damping: float = DAMPING) -> np.ndarray:
    """``J^+ b`` = ``J^T (J J^T + damping I)^-1 b`` (n,) or (n, k), the damped least-squares
    step towards the task-space error ``b`` (m,) or (m, k); without ``b``, ``J^+`` (n, m)."""
    return J.T @ damped_gram_solve(J, np.eye(J.shape[0]) if b is None else b, damping)

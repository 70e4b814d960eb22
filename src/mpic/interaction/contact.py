r"""The threshold contact model (16) with hysteresis, and masking K_e by its contact state.

Sign convention: ``F_ext`` is the wrench the robot exerts on the environment,
``F_env = K_e (p - p_o)`` (8); pressing down onto a table gives a negative ``F_z``. The
threshold model therefore looks at ``|F_i|``. The geometric model (17) is
:class:`mpic.interaction.plane.Plane`.
"""

from __future__ import annotations

import numpy as np

from mpic._checks import finite_array

__all__ = ["ThresholdContact", "masked_stiffness"]


# --------------------------------------------------------------------------------------------
# threshold model (16)
# --------------------------------------------------------------------------------------------
class ThresholdContact:
    """Per-direction contact detection from the measured wrench, eq. (16), with hysteresis.

    Direction i switches to "in contact" when ``|F_i| > epsilon_i`` and back to "free" when
    ``|F_i| < epsilon_i - hysteresis_i``; in between it keeps its state.

    Parameters
    ----------
    epsilon : (6,) array
        Thresholds [N, N, N, N*m, N*m, N*m], > 0 (``np.inf`` disables a direction).
    hysteresis : (6,) array
        Hysteresis widths, same units, ``0 <= hysteresis_i <= epsilon_i`` (zeros by default).
    """

    def __init__(self, epsilon, hysteresis=None):
        eps = np.asarray(epsilon, dtype=np.float64)
        if eps.shape != (6,):
            raise ValueError(f"epsilon: expected shape (6,), got {eps.shape}")
        if np.any(np.isnan(eps)) or np.any(eps <= 0):
            raise ValueError(f"epsilon: expected values > 0 [N, N*m], got {eps!r}")
        hys = (np.zeros(6) if hysteresis is None
               else finite_array("hysteresis", hysteresis, (6,), nonnegative=True))
        finite = np.isfinite(eps)
        if np.any(hys[finite] > eps[finite]):
            raise ValueError(
                f"hysteresis: expected hysteresis <= epsilon per direction, got {hys!r} for "
                f"epsilon {eps!r}"
            )
        self.epsilon = eps.copy()
        self.hysteresis = hys.copy()
        self.epsilon.setflags(write=False)
        self.hysteresis.setflags(write=False)
        self._state = np.zeros(6, dtype=bool)

    @property
    def in_contact(self) -> np.ndarray:
        """Current contact mask (6,) (a copy)."""
        return self._state.copy()

    def reset(self) -> None:
        """All directions free."""
        self._state[:] = False

    def update(self, F_ext_task) -> np.ndarray:
        """Update with a measured wrench in the task frame (6,) [N, N*m]; returns the mask (6,)."""
        F = finite_array("F_ext_task", F_ext_task, (6,))
        a = np.abs(F)
        self._state = np.where(self._state, a >= self.epsilon - self.hysteresis, a > self.epsilon)
        return self._state.copy()


def masked_stiffness(K_e, mask) -> np.ndarray:
    """Zero the rows and columns of ``K_e`` (6, 6) (task frame) in free directions.

    ``mask`` (6,) bool is True where in contact (eq. (16): ``K_e,i = 0`` when free). ``inf``
    entries of rigid directions are kept where in contact.
    """
    K = np.asarray(K_e, dtype=np.float64)
    if K.shape != (6, 6):
        raise ValueError(f"K_e: expected shape (6, 6), got {K.shape}")
    if np.any(np.isnan(K)):
        raise ValueError(f"K_e: expected no NaN, got {K!r}")
    m = np.asarray(mask)
    if m.shape != (6,) or m.dtype != bool:
        raise ValueError(f"mask: expected a bool array of shape (6,), got {m.dtype} {m.shape}")
    keep = np.outer(m, m)
    return np.where(keep, K, 0.0)

"""The command's rate and joint limits, compiled (no allocation; the caller names the joints).

Both kernels write the limited command into ``out`` and return the bit mask of the joints
they changed (bit i: joint i), so the controller's sentence (``"rate limit on joints [..]"``)
is built only when one acted (:func:`joints_of`).
"""

from __future__ import annotations

from numba import njit

__all__ = ["rate_limit_kernel", "joint_limit_kernel", "joints_of"]


@njit(cache=True)
def rate_limit_kernel(out, q_d, q_next, rate) -> int:
    """``out = q_d + clip(q_next - q_d, -rate, rate)`` (n,) [rad]; ``rate`` (n,) the largest
    step per period [rad]. Returns the mask of the joints whose step was over ``rate``."""
    mask = 0
    for i in range(q_d.shape[0]):
        step = q_next[i] - q_d[i]
        if abs(step) > rate[i]:
            mask |= 1 << i
            step = min(max(step, -rate[i]), rate[i])
        out[i] = q_d[i] + step
    return mask


@njit(cache=True)
def scale_step_kernel(out, q_d, q_next, rate) -> int:
    """``out = q_d + s (q_next - q_d)`` (n,) [rad] with the one factor ``s = min(1, min_i
    rate_i / |q_next_i - q_d_i|)``: the step shortened along its own direction until every
    joint is within ``rate`` (n,) [rad per period] (:func:`rate_limit_kernel` clips joint by
    joint, which turns the step). Returns the mask of the joints whose step was over ``rate``."""
    mask = 0
    s = 1.0
    for i in range(q_d.shape[0]):
        step = abs(q_next[i] - q_d[i])
        if step > rate[i]:
            mask |= 1 << i
            s = min(s, rate[i] / step)
    for i in range(q_d.shape[0]):
        out[i] = q_d[i] + s * (q_next[i] - q_d[i]) if mask else q_next[i]
    return mask


@njit(cache=True)
def joint_limit_kernel(out, lo, hi) -> int:
    """``out`` (n,) [rad] clipped in place to ``[lo, hi]``; the mask of the joints outside."""
    mask = 0
    for i in range(out.shape[0]):
        if out[i] < lo[i] or out[i] > hi[i]:
            mask |= 1 << i
            out[i] = min(max(out[i], lo[i]), hi[i])
    return mask


def joints_of(mask: int, n: int) -> list[int]:
    """The joints (indices < ``n``) whose bit is set in ``mask``."""
    return [i for i in range(n) if mask >> i & 1]

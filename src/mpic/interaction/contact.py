r"""Contact models: force threshold with hysteresis (16) and a geometric environment (17).

Sign convention: ``F_ext`` is the wrench the robot exerts on the environment,
``F_env = K_e (p - p_o)`` (8); pressing down onto a table gives a negative ``F_z``. The
threshold model therefore looks at ``|F_i|``.

Geometric model (17): every object has a task frame ``R_world_obj`` whose z axis is the
outward surface normal at the contact, and a task-frame stiffness ``K_e`` (6, 6) with only the
normal (z) translational entry set (frictionless contact: only the normal is motion
constrained, the paper's Fig. 2). The *penetration depth* is positive inside the object [m].

Smooth contact indicator for the prediction
-------------------------------------------
Inside the MPC prediction a hard switch ``K_e = 0 / K_e > 0`` has no useful gradient. The njit
helper :func:`contact_indicator` is a C1 smooth step ``s(depth)`` in [0, 1]::

    s = 0                       depth <= -band/2   (free, more than band/2 above the surface)
    s = 3 t^2 - 2 t^3,          t = depth/band + 1/2
    s = 1                       depth >= +band/2   (in contact)

with ``s(0) = 1/2``. ``band`` [m] is the total width of the transition: the MPC starts to "see"
the contact when the predicted tool point is ``band/2`` above the surface and uses
``s(depth) K_e`` as the environment stiffness. A band of a few millimetres (e.g. 2-5 mm, larger
than the per-step motion ``|v| * dt``) lets the optimizer slow down before impact; a band of
0 is the hard switch of (17) (``s`` = 1 for depth >= 0, derivative 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from mpic._checks import finite_array

__all__ = [
    "Box",
    "ContactQuery",
    "EnvironmentModel",
    "Plane",
    "ThresholdContact",
    "contact_indicator",
    "masked_stiffness",
    "plane_depth",
]


def _finite(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    return finite_array(name, value, shape, frozen=True)


def _stiffness_value(name: str, k) -> float:
    k = float(k)
    if math.isnan(k) or k < 0:
        raise ValueError(f"{name}: expected a value >= 0 N/m (np.inf for rigid), got {k!r}")
    return k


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
        hys = np.zeros(6) if hysteresis is None else np.asarray(hysteresis, dtype=np.float64)
        if hys.shape != (6,):
            raise ValueError(f"hysteresis: expected shape (6,), got {hys.shape}")
        if not np.all(np.isfinite(hys)) or np.any(hys < 0):
            raise ValueError(f"hysteresis: expected finite values >= 0, got {hys!r}")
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
        F = np.asarray(F_ext_task, dtype=np.float64)
        if F.shape != (6,):
            raise ValueError(f"F_ext_task: expected shape (6,), got {F.shape}")
        if not np.all(np.isfinite(F)):
            raise ValueError(f"F_ext_task: expected finite values, got {F!r}")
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


# --------------------------------------------------------------------------------------------
# smooth helpers usable inside the prediction
# --------------------------------------------------------------------------------------------
@njit(cache=True, fastmath=False)
def contact_indicator(depth, band):
    """Smooth contact indicator and its derivative: ``(s, ds/ddepth)``.

    Parameters
    ----------
    depth : float
        Penetration depth [m], positive inside the object.
    band : float
        Total transition width [m], >= 0 (see the module docstring); 0 is the hard step.

    Returns
    -------
    s : float
        Indicator in [0, 1].
    ds : float
        Derivative ds/ddepth [1/m].
    """
    if band <= 0.0:
        return (1.0 if depth >= 0.0 else 0.0), 0.0
    t = depth / band + 0.5
    if t <= 0.0:
        return 0.0, 0.0
    if t >= 1.0:
        return 1.0, 0.0
    return t * t * (3.0 - 2.0 * t), 6.0 * t * (1.0 - t) / band


@njit(cache=True, fastmath=False)
def plane_depth(p, point, normal):
    """Penetration depth [m] of ``p`` (3,) below the plane through ``point`` (3,) with unit
    outward ``normal`` (3,); ``d depth / dp = -normal``."""
    return -(
        (p[0] - point[0]) * normal[0]
        + (p[1] - point[1]) * normal[1]
        + (p[2] - point[2]) * normal[2]
    )


# --------------------------------------------------------------------------------------------
# geometric objects (17)
# --------------------------------------------------------------------------------------------
def _frame_from_normal(normal: np.ndarray, x_hint: np.ndarray | None) -> np.ndarray:
    z = normal
    if x_hint is None:
        x_hint = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = x_hint - (x_hint @ z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError(f"x_axis: expected a vector not parallel to the normal, got {x_hint!r}")
    x = x / nx
    return np.column_stack([x, np.cross(z, x), z])


def _normal_stiffness_matrix(k: float) -> np.ndarray:
    K = np.zeros((6, 6))
    K[2, 2] = k
    return K


@dataclass(frozen=True)
class ContactQuery:
    """Result of :meth:`EnvironmentModel.query` for one tool position.

    Attributes
    ----------
    depth : float
        Penetration depth [m] (> 0 inside, < 0 distance outside).
    in_contact : bool
        ``depth >= 0`` (eq. (17)).
    index : int
        Index of the object in the model.
    R_world_obj : (3, 3) array
        Task frame (z = outward normal) in the world frame.
    K_e : (6, 6) array
        The object's stiffness in its task frame [N/m, N*m/rad] (whether or not in contact;
        multiply by ``in_contact`` or :func:`contact_indicator` as needed).
    normal : (3,) array
        Outward normal in the world frame (= ``R_world_obj[:, 2]``).
    """

    depth: float
    in_contact: bool
    index: int
    R_world_obj: np.ndarray
    K_e: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class Plane:
    """A half-space below a plane (the object fills ``(p - point) . normal < 0``).

    Parameters
    ----------
    point : (3,) array
        A point on the surface, world frame [m].
    normal : (3,) array
        Outward normal (normalized on construction).
    stiffness : float
        Normal stiffness [N/m], >= 0; ``np.inf`` for rigid.
    x_axis : (3,) array, optional
        Hint for the task frame's x axis (projected onto the plane).
    """

    point: np.ndarray
    normal: np.ndarray
    stiffness: float
    x_axis: np.ndarray | None = None
    R_world_obj: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "point", _finite("point", self.point, (3,)))
        n = np.asarray(_finite("normal", self.normal, (3,)))
        nn = np.linalg.norm(n)
        if nn < 1e-12:
            raise ValueError(f"normal: expected a non-zero vector, got {n!r}")
        n = n / nn
        n.setflags(write=False)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "stiffness", _stiffness_value("stiffness", self.stiffness))
        hint = None if self.x_axis is None else _finite("x_axis", self.x_axis, (3,))
        R = _frame_from_normal(n, None if hint is None else np.array(hint))
        R.setflags(write=False)
        object.__setattr__(self, "R_world_obj", R)

    @property
    def K_e(self) -> np.ndarray:
        """Task-frame stiffness (6, 6): only the normal translational entry."""
        return _normal_stiffness_matrix(self.stiffness)

    def depth_and_frame(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Penetration depth [m] of ``p`` (3,) and the task frame (3, 3)."""
        return float(plane_depth(p, self.point, self.normal)), self.R_world_obj


@dataclass(frozen=True)
class Box:
    """A solid box.

    Parameters
    ----------
    center : (3,) array
        Centre, world frame [m].
    half_extents : (3,) array
        Half side lengths along the box axes [m], > 0.
    R_world_box : (3, 3) array
        Box orientation in the world frame.
    stiffness : float
        Normal stiffness of every face [N/m], >= 0; ``np.inf`` for rigid.

    Notes
    -----
    The depth is minus the exact signed distance to the box surface. The task frame is that of
    the face with the largest ``|l_k| - h_k`` (``l`` the point in box coordinates): the nearest
    face inside, the face whose slab the point has left farthest outside (at edges and corners
    the dominating face).
    """

    center: np.ndarray
    half_extents: np.ndarray
    R_world_box: np.ndarray
    stiffness: float

    def __post_init__(self):
        object.__setattr__(self, "center", _finite("center", self.center, (3,)))
        h = _finite("half_extents", self.half_extents, (3,))
        if np.any(h <= 0):
            raise ValueError(f"half_extents: expected values > 0 m, got {h!r}")
        object.__setattr__(self, "half_extents", h)
        R = _finite("R_world_box", self.R_world_box, (3, 3))
        if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-9 or np.linalg.det(R) < 0:
            raise ValueError(f"R_world_box: expected a rotation matrix, got {R!r}")
        object.__setattr__(self, "R_world_box", R)
        object.__setattr__(self, "stiffness", _stiffness_value("stiffness", self.stiffness))

    @property
    def K_e(self) -> np.ndarray:
        """Task-frame stiffness (6, 6): only the normal translational entry."""
        return _normal_stiffness_matrix(self.stiffness)

    def depth_and_frame(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        """Penetration depth [m] of ``p`` (3,) and the task frame (3, 3) of the active face."""
        R = self.R_world_box
        loc = R.T @ (np.asarray(p, dtype=float) - self.center)
        excess = np.abs(loc) - self.half_extents
        k = int(np.argmax(excess))
        outside = np.maximum(excess, 0.0)
        sd = float(np.linalg.norm(outside)) if np.any(excess > 0) else float(excess[k])
        sign = 1.0 if loc[k] >= 0 else -1.0
        z = sign * R[:, k]
        x = R[:, (k + 1) % 3]
        frame = np.column_stack([x, np.cross(z, x), z])
        return -sd, frame


class EnvironmentModel:
    """A set of geometric objects with stiffness, eq. (17).

    Parameters
    ----------
    objects : sequence of Plane or Box
        At least one object.
    """

    def __init__(self, objects):
        objs = tuple(objects)
        if not objs:
            raise ValueError("objects: expected at least one Plane or Box, got none")
        for i, o in enumerate(objs):
            if not isinstance(o, Plane | Box):
                raise ValueError(f"objects[{i}]: expected a Plane or Box, got {type(o).__name__}")
        self.objects = objs

    def query(self, p_world) -> ContactQuery:
        """Contact state of a (predicted) tool position ``p_world`` (3,) [m].

        The object with the largest depth (deepest penetration, or nearest when free) is
        reported.
        """
        p = np.asarray(p_world, dtype=np.float64)
        if p.shape != (3,):
            raise ValueError(f"p_world: expected shape (3,), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"p_world: expected finite values, got {p!r}")
        best = None
        for i, o in enumerate(self.objects):
            d, R = o.depth_and_frame(p)
            if best is None or d > best[0]:
                best = (d, i, R)
        d, i, R = best
        return ContactQuery(
            depth=d,
            in_contact=bool(d >= 0.0),
            index=i,
            R_world_obj=R,
            K_e=self.objects[i].K_e,
            normal=R[:, 2].copy(),
        )

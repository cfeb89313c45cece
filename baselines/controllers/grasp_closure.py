"""The grasp-closure guard: keep a command within the motions that two rigid grasps of a closed chain allow.

The box and the three-panel wallet form a closed kinematic chain with the two grippers: the gripper poses
``q = [x1, y1, th1, x2, y2, th2]`` must satisfy ``c(q) = 0``
(:class:`shapeservo_gym.sim.objects.GraspClosure`: the box's relative pose, the wallet's middle-panel
length; 3 and 1 residuals). A velocity with a component along ``A = dc/dq`` cannot be followed by the
object: the grasps strain, up to their force limit, and slip (``info["grasp_strain"]``). A law on an
estimated Jacobian does not see that direction as forbidden: a slipping grasp still drags the object a
little, so the estimate reads a response there, and the law keeps driving along it (measured on the
tuning tasks: every wallet task the four controllers lost slipped, with a median largest strain of 7 cm).

The guard acts twice. The law's pseudo-inverse solves within the allowed motions: ``J^+ b`` becomes
``L_w N (J L_w N)^+ b`` with ``N`` an orthonormal basis of the null space of ``A L_w``
(:func:`allowed_basis`), the least-squares answer among the motions the grasps can follow rather than
the unconstrained one cut down afterwards. Then the velocity (the law's, or the return rule's) is replaced
by the nearest one, in the pseudo-inverse's metric ``W = L_w^2``, whose closure rate is ``A u' = -k c``:

    u' = u - W A^T (A W A^T)^-1 (A u + k c)

which leaves an allowed motion as it is, removes a forbidden part, and lets a residual ``c`` (an earlier
strain, the exploration's) decay at the rate ``k`` (``closure_gain``, 1/s). It reads the gripper poses of
the observation and the object's geometry, never the simulator. The paper's laws
have no such term; the grasp of its experiments was the same for every object.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLOSURE_GAIN", "allowed_basis", "guard_closure", "poses_from_observation"]

#: Default rate (1/s) at which the guard brings a closure residual back to zero.
CLOSURE_GAIN = 1.0


def guard_closure(u: np.ndarray, c: np.ndarray, A: np.ndarray, gain: float, metric: np.ndarray) -> np.ndarray:
    """``u - W A^T (A W A^T)^-1 (A u + gain c)`` with ``W = diag(metric)^2`` (module docstring).

    Args:
        u: the velocity (6,), SI.
        c: the closure residual at the observed poses (m,), m (:meth:`GraspClosure.residual`).
        A: its Jacobian (m, 6) (:meth:`GraspClosure.jacobian`).
        gain: the residual's decay rate ``k`` (1/s, >= 0).
        metric: the per-axis scale of the metric (6,), > 0 (the pseudo-inverse's ``L_w``).
    """
    AW = A * (np.asarray(metric, dtype=np.float64) ** 2)
    return u - AW.T @ np.linalg.solve(AW @ A.T, A @ u + gain * c)


def allowed_basis(A: np.ndarray, metric: np.ndarray) -> np.ndarray:
    """An orthonormal basis (6, 6 - m) of the motions ``x`` (in units of ``metric``, ``u = metric * x``) that
    keep the closure, ``A (metric * x) = 0``: the null space of ``A diag(metric)``, from its SVD.
    """
    Am = A * np.asarray(metric, dtype=np.float64)
    return np.linalg.svd(Am)[2][A.shape[0] :].T


def poses_from_observation(values: np.ndarray, workspace: tuple[float, float]) -> np.ndarray:
    """Gripper poses (2, 3) (m, rad) from the observation's normalised ``[2x/W - 1, 2y/H - 1, theta/pi]`` x 2.

    ``workspace = (W, H)`` is the camera's table area (m); angles come back wrapped to ``[-pi, pi)``.
    """
    v = np.asarray(values, dtype=np.float64).reshape(2, 3)
    width, height = workspace
    return np.column_stack([(v[:, 0] + 1.0) * (0.5 * width), (v[:, 1] + 1.0) * (0.5 * height), v[:, 2] * np.pi])

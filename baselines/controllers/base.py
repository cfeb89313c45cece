"""Shared machinery of the model-based shape-servoing policies.

A :class:`ShapeServoController` is an SB3-style policy: ``predict(observation, state, episode_start,
deterministic) -> (action, state)``. It reads ``observation["achieved_goal"]`` (the features
``s``) and ``observation["desired_goal"]`` (``s_d``), and with the grasp-closure guard (below) the gripper
poses of ``observation["observation"]``; it remembers the velocities it commanded, and is built from the
control period and the velocity limits (:meth:`ShapeServoController.from_env`; with the guard, also the
object's closure geometry and the camera's table area).

Signals at step ``k`` (SI units; ``r_k = sum_{i<k} u_i dt`` is the commanded displacement)::

    e1 = s_k - s_d,            sdot = D(s)_k,   sddot = D(D(s))_k,
    ds = s_k - s_{k-1},        u_f  = D(r)_k,   udot  = D(D(r))_k,   dr = u_{k-1} dt

with ``D`` the low-pass filtered difference of :mod:`.filters` (time constant ``derivative_tau``).
The same filter runs on ``s`` and on ``r`` (a matched, "filtered regressor"), so on a linear plant
``s_k = s_0 + J r_k`` the identities ``sdot = J u_f`` and ``sddot = J udot`` hold exactly, with no
filter lag between the two sides of ``e2 = sdot - J u_f``. ``u_f`` is ``u_{k-1}`` low-passed.

Episode anatomy: the first ``6 (4 exploration_steps + 3 exploration_pause)`` steps (72 by default, 2.4 s
at 30 Hz; :attr:`ShapeServoController.exploration_length`) are the Jacobian initialisation of Algorithm 1 line 2.
``from_env`` sets the exploration options of the env's object where :mod:`.object_defaults` has them (the sponge:
180 steps; the box: 48). For each of six exploration directions
``d_j`` in turn the policy commands ``+a``, ``-a``, ``-a``, ``+a`` times ``exploration_amplitude * L d_j``
(``L = diag(velocity_limits)``), each for ``exploration_steps`` steps, so the grippers go out, back
through the start, the other way and back to the start. The directions are the six velocity axes
(``exploration_basis="axes"``, the literal reading of SPEC section 8) or, by default (``"dual"``), the
common and the differential motion of the two grippers along each axis, ``(e_j + e_{j+3})`` and
``(e_j - e_{j+3})`` for x, y and the angle: the same span, hence the same ``J(0)`` on a linear plant,
but an object held rigidly by both grippers (the RigidBox) responds only to their common motion,
so one-gripper strokes of a few millimetres move it by nothing or by a solver artefact, whereas the
common strokes measure it. The default stroke is ``1.0 * limit`` for 3
steps (6 mm, 0.02 rad per stroke), which moves the features by several times the image-noise floor
(``docs/design_notes.md`` records the measurements behind these defaults).
``J(0)`` is the least-squares fit of the observed features on the commanded displacement with an
intercept (``s_k - mean(s)`` on ``r_k - mean(r)``): regressing levels rather than per-step
differences uses the white frame noise optimally (a difference doubles its variance).
These are real env actions and count in the episode. Then the law of the subclass runs.

Every law ends in ``u = J^+ b``; ``J^+`` is a damped pseudo-inverse taken in limit-normalised
coordinates, ``J^+ b = L_w (J L_w)^+_damped b`` with ``L_w = diag(velocity_limits)``, its angular entries
times ``rotation_weight`` (default 1): the minimum-norm solution is measured
in action units (metres and radians made commensurate by their limits; a weight below 1 makes a rotation
dearer than a translation, so a small shape error is not mapped onto full-scale rotations), and the
damping (:func:`damped_pinv_solve`) keeps it bounded when ``J`` is rank-deficient (the RigidBox); an
optional relative singular-value cutoff ``pinv_rcond`` truncates it (off by default: on the
deformables it discards weak but real directions the goal needs).
Finally ``u`` is scaled down uniformly (direction kept) into the limits and mapped through
``velocity_to_action``; the velocity the env will apply is remembered as ``u_{k-1}`` for the next step.

Discrete-time safeguard shared by the four laws, the **hold band** (SPEC section 8): with
``e1_f`` the error low-passed by the derivative filter (time constant ``derivative_tau``), the policy
*holds* (commands ``u = 0`` and freezes the Jacobian adaptation, except in the visual-servoing laws' lagged-response
model, which learns from the object's settling) once ``||e1_f|| <= hold_band`` and
resumes the law once ``||e1_f|| > release_band`` (hysteresis; defaults 0.6 and 0.9 times the env's
success tolerance, 0.018 and 0.027). Why: inside the tolerance ``e1`` is a few times the image-noise
floor (0.002-0.008), and every law maps it through ``J^+``, whose weak directions (gripper rotations)
amplify noise into full-scale motion (without the band FTSMC saturated a velocity component on most
steps after the first reach). An object at rest when the band is entered stays there; one reached
while still moving creeps on, and the law resumes once it leaves the release band. The hold
decision reads the low-passed error because single frames spike: near a mirror-symmetric shape
phi_7 -> 0 and the log-Hu s7 jumps from one frame to the next. The band acts in closed loop
only: :meth:`observe` (an imposed motion) keeps estimating. Optional, off by default: a slew-rate
limit ``|u_k - u_{k-1}| <= slew_rate * dt * limit`` per axis (``slew_rate`` in 1/s). On by default: a stall rule
that also holds once the low-passed error has made no progress for ``stall_hold`` seconds (default 1 s) inside
``stall_band`` (default 0.0225, between the two bands), so that an error stalled inside the tolerance above
``hold_band`` stops the law instead of leaving it to act on its estimate there; ``stall_hold=0`` turns it off.
On by default: the hold's **lead** (``hold_lead = 0.3`` s): the hold is also entered once the low-passed error
extrapolated ``hold_lead`` ahead along the filtered feature rate, ``||e1_f + hold_lead * sdot|| <= hold_band``,
provided ``||e1_f|| <= release_band``. The low-pass delays the hold decision by about ``derivative_tau`` (0.2 s),
and a deformable object goes on moving for a while after the grippers stop, so a law that stops only once the
lagged error is in the band passes through it (and a law hovering near the goal misses its brief dips);
``hold_lead=0`` turns it off.
Optional (off in the base class, on by default in :class:`~baselines.controllers.RLS` and
:class:`~baselines.controllers.LKF`): a **return rule**. The policy keeps, as *home*, the commanded displacement
``r`` at which the low-passed error was smallest since the law started; once that error has grown past both
``return_ratio`` times its smallest value and ``return_band``, the estimate has demonstrably led the law away, and
the policy drives its grippers straight back to home (``u = (r_home - r) / dt``, saturated uniformly, so a straight
line at the limit speed; the estimator learns from that motion too), at most ``return_limit`` times an episode,
then holds there if home was inside ``release_band`` and otherwise lets the law resume on the corrected estimate.
For the box and the three-panel wallet (on by default through :meth:`ShapeServoController.from_env`'s
``closure_guard``): the **grasp-closure guard** (:mod:`.grasp_closure`). Two rigid grasps of a closed chain
allow only the gripper motions that keep the chain closed, ``A u = 0`` with ``A = dc/dq`` of the closure
residual ``c`` of the observed gripper poses (the wallet's middle panel keeps its length, the box its relative
pose). The pseudo-inverse then solves within those motions, ``J^+ b = L_w N (J L_w N)^+ b`` with ``N`` a basis
of the null space of ``A L_w``, and the velocity of the law or the return rule is made to satisfy
``A u = -closure_gain c`` (default 1/s) by its nearest correction in the metric ``L_w^2``, so a strain left
by the exploration decays and the law never pulls a grasp apart (without it the laws drove the wallet's grasps
far past their slip distance of 1 cm: a median largest strain of 7 cm in the tuning episodes they lost). The
exploration's strokes are left as they are.
The measurements behind the band, the cutoff, the slew-rate, the stall-rule, the lead and the guard's defaults:
``docs/design_notes.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from baselines.controllers.estimators import fit_jacobian_least_squares
from baselines.controllers.filters import lowpass_alpha
from baselines.controllers.grasp_closure import CLOSURE_GAIN, allowed_basis, guard_closure, poses_from_observation
from baselines.controllers.jacobian_priors import has_prior, prior_jacobian
from baselines.controllers.object_defaults import object_defaults as tuned_for_object
from shapeservo_gym.actions import ACTION_DIM, velocity_to_action
from shapeservo_gym.sim.objects import GraspClosure, grasp_closure
from shapeservo_gym.validation import check_choice, check_int, check_real, real_array

#: Whether :meth:`ShapeServoController.from_env` turns the grasp-closure guard on by default (box, wallet).
CLOSURE_GUARD = True
#: Default dimension of the feature vector ``s``: the paper's 10 contour moments. A controller built by
#: :meth:`ShapeServoController.from_env` takes the env's (``observation_space["achieved_goal"]``).
N_FEATURES = 10
#: Dimension of the velocity command ``u = [vx1, vy1, w1, vx2, vy2, w2]``.
N_INPUTS = ACTION_DIM
#: The paper's control period (s): a 30 FPS camera.
DEFAULT_CONTROL_DT = 1.0 / 30.0
#: The paper's velocity limits (m/s, m/s, rad/s, m/s, m/s, rad/s).
DEFAULT_VELOCITY_LIMITS = (0.06, 0.06, 0.2, 0.06, 0.06, 0.2)

#: The env's default success tolerance on ``||e1||``; the hold bands are fractions of it.
DEFAULT_SUCCESS_TOLERANCE = 0.03
#: ``hold_band`` and ``release_band`` as fractions of the success tolerance (see ``from_env``).
HOLD_FRACTION = 0.6
RELEASE_FRACTION = 0.9
#: The stall rule's progress: the low-passed ``||e1||`` below this fraction of its smallest value so far.
STALL_PROGRESS = 0.98
#: Default ``stall_hold`` (s): hold once the error inside ``stall_band`` has not progressed for this long.
STALL_HOLD = 1.0
#: Default ``hold_lead`` (s): the hold is also entered once the error extrapolated this far ahead is in the band.
HOLD_LEAD = 0.3
#: ``return_band`` as a fraction of the success tolerance (see ``from_env``): the return rule's floor.
RETURN_FRACTION = 1.5
#: Default ``return_limit``: returns per episode.
RETURN_LIMIT = 2

_TINY = 1e-12
#: Default weight of the angular axes in the pseudo-inverse's metric (see :class:`ShapeServoController`).
ROTATION_WEIGHT = 1.0
#: Bases of the exploratory motions (see :class:`ShapeServoController`).
EXPLORATION_BASES = ("axes", "dual")
#: Models of the exploration fit of ``J(0)`` (see :class:`ShapeServoController`).
EXPLORATION_FITS = ("global", "trend", "jumps")
#: The ``"jumps"`` fit: a step is a jump when its one-step residual ``||ds - J dr||`` exceeds
#: ``max(JUMP_FLOOR, JUMP_FACTOR * median)`` over the exploration's steps (``JUMP_FLOOR`` in feature units) ...
JUMP_FACTOR = 4.0
JUMP_FLOOR = 0.01
#: ... and at most this share of the exploration's steps (the largest residuals) is taken as jumps.
JUMP_SHARE = 0.1


def damped_pinv_solve(J: np.ndarray, b: np.ndarray, damping: float, rcond: float = 0.0) -> np.ndarray:
    """Damped (and optionally truncated) least squares ``x ~ J^+ b``.

    With ``rcond = 0`` (the default) ``x = (J^T J + mu^2 I)^{-1} J^T b``,
    ``mu^2 = damping^2 * trace(J^T J) / n + 1e-12``: directions whose singular value is below about
    ``damping`` times the RMS singular value of ``J`` are attenuated, so a rank-deficient ``J`` (the
    RigidBox: s1..s7 do not depend on u) gives a bounded ``x``.

    With ``rcond > 0`` the same filter is applied through the SVD ``J = U S V^T``,
    ``x = sum_i s_i / (s_i^2 + mu^2) (u_i . b) v_i``, and the singular triplets with
    ``s_i < rcond * s_max`` are discarded (a truncated SVD). Returns zeros if the solve fails or the
    result is not finite.
    """
    n = J.shape[1]
    if rcond <= 0.0:
        JtJ = J.T @ J
        mu2 = damping * damping * np.trace(JtJ) / n + _TINY
        JtJ.flat[:: n + 1] += mu2
        try:
            x = np.linalg.solve(JtJ, J.T @ b)
        except np.linalg.LinAlgError:
            return np.zeros(n)
    else:
        try:
            U, sv, Vt = np.linalg.svd(J, full_matrices=False)
        except np.linalg.LinAlgError:
            return np.zeros(n)
        mu2 = damping * damping * float(sv @ sv) / n + _TINY
        f = sv / (sv * sv + mu2)
        f[sv < rcond * sv[0]] = 0.0
        x = Vt.T @ (f * (U.T @ b))
    return x if np.isfinite(x).all() else np.zeros(n)


def as_gain_matrix(value: object, n: int, name: str) -> np.ndarray:
    """A gain given as a scalar, a (n,) diagonal or a (n, n) symmetric positive-definite matrix.

    Raises:
        TypeError: if ``value`` is not real numbers (:func:`~shapeservo_gym.validation.real_array`).
        ValueError: if it is not finite, has another shape, or is not positive (definite).
    """
    K = real_array(value, name)
    if K.ndim == 0:
        K = np.full(n, float(K))
    if K.shape == (n,):
        if not np.all(K > 0):
            raise ValueError(f"{name} must be positive, got {K.tolist()}")
        return np.diag(K)
    if K.shape != (n, n):
        raise ValueError(f"{name} must be a scalar, ({n},) or ({n}, {n}), got shape {K.shape}")
    if not (np.allclose(K, K.T) and np.all(np.linalg.eigvalsh(K) > 0)):
        raise ValueError(f"{name} must be a symmetric positive-definite matrix")
    return K


def env_feature_dim(env: Any) -> int:
    """The feature dimension of ``env``: ``observation_space["achieved_goal"].shape[0]``.

    Read from ``env`` (a wrapper forwards its space), else ``env.unwrapped``; :data:`N_FEATURES` when
    neither has a Dict observation space with an ``"achieved_goal"`` entry.
    """
    for holder in (env, getattr(env, "unwrapped", None)):
        space = getattr(holder, "observation_space", None)
        try:
            return int(space["achieved_goal"].shape[0])
        except (TypeError, KeyError, IndexError, AttributeError):
            continue
    return N_FEATURES


class ShapeServoController:
    """Base class: observation parsing, exploration, derivative filters, saturation, ``predict``.

    Public: :meth:`predict` (SB3 protocol), :meth:`observe` (open loop: impose the velocity, keep
    estimating), :meth:`reset`, :meth:`from_env`, and the read-only :attr:`jacobian` (``J_hat``,
    n x 6, n = :attr:`n_features`), :attr:`last_velocity` (``u_{k-1}``, SI) and :attr:`is_exploring`.
    Signals of the last step (``e1``, ``e2 = sdot - J u_f``, ``sdot``, ``sddot``, ``u_f``, ``udot``, ``ds``, ``dr``) are
    attributes.

    Subclasses implement ``_initialise(J0, dR)`` (start the estimator from the exploration fit),
    ``_update_estimate()`` (learn from the signals of this step; not called while holding unless the subclass sets
    ``_adapt_while_holding``) and ``_control() -> u`` (SI).

    Args:
        n_features: Dimension n of the features ``s`` (the goals of the observation), an int >= 1; default 10
            (the paper's moments; :meth:`from_env` reads the env's). The Jacobian is n x 6.
        control_dt: Control period ``dt`` (s), > 0; default 1/30.
        velocity_limits: Per-axis limits, a positive (6,) array (m/s, rad/s); default
            ``[0.06, 0.06, 0.2, 0.06, 0.06, 0.2]``. ``u`` is scaled down uniformly (direction kept) to respect
            them, then mapped through ``velocity_to_action``.
        exploration_amplitude: Exploratory speed as a fraction of each axis limit, in (0, 1]; default 1.0.
        exploration_steps: Steps per exploratory stroke (each direction takes 4 strokes), an int >= 0;
            default 3; 0 disables exploration (then ``initial_jacobian`` is required).
        exploration_pause: Steps of rest (zero velocity) after each of the three strokes of a direction
            (out, through, back), an int >= 0; default 0. A pause lets a slow object approach its quasi-static
            response before the next stroke; the exploration then takes ``6 (4 n + 3 P)`` steps.
        initial_jacobian: A finite (n, 6) array or None. If given, ``J(0)`` is this matrix and no
            exploration is done.
        damping: Relative damping (>= 0) of the pseudo-inverse of ``J L`` (see :func:`damped_pinv_solve`);
            default 0.05 (singular values below 5 % of the RMS one are attenuated).
        pinv_rcond: Relative singular-value cutoff of that pseudo-inverse, in [0, 1): directions of ``J L``
            with a singular value below ``pinv_rcond`` times the largest are discarded; default 0 (off).
        exploration_basis: ``"dual"`` or ``"axes"``. Exploration directions: common and differential gripper
            motion per axis (default) or the six velocity axes one by one (see the module docstring).
        derivative_tau: Time constant (s, >= 0) of the derivative low-pass; default 0.2 (``alpha = 1/7`` at
            30 Hz): the filtered ``sdot`` then has a noise std of about 0.006 /s and ``sddot`` 0.026 /s^2 per
            component for 0.0013 frame noise (raw differences: 0.055 and 2.9).
        jump_threshold: None or a float > 0. If set, a step change ``||s_k - s_{k-1}||`` above it is taken as
            a new episode (reset). Off by default: a new episode is detected by ``episode_start`` or a change
            of ``s_d``.
        exploration_fit: The least-squares model of ``J(0)``: ``"global"`` (default: the features on the
            displacement with one intercept), ``"jumps"`` (the same with a level shift at each step the
            linear response cannot explain: a snap-through or a single-frame spike; see
            :meth:`_fit_exploration`; the ElasticCable's entry of
            :data:`~baselines.controllers.object_defaults.OBJECT_DEFAULTS`) or ``"trend"`` (an intercept and
            a linear drift in time per exploration direction: a creep of the object during a direction's
            strokes, which the antisymmetric out-through-back stroke pattern correlates with, is not read as
            its response).
        exploration_shrink: Soft threshold (>= 0, in standard errors) on the ``"global"`` fit: each entry of
            ``J(0)`` moves towards zero by ``exploration_shrink`` times its standard error (from the fit's
            residual variance per feature and ``(R^T R)^-1``), and to zero if it is within that; default 0
            (off). An entry the strokes do not resolve above the image noise then does not steer the law.
        exploration_retries: How many times (an int >= 0; default 0) the exploration is run again when the
            features do not come back with the grippers: the strokes end where they started, so an object
            that responds elastically returns to its start features; if ``||s_end - s_start||`` exceeds
            ``exploration_return_tol`` (default 0.02, a few times the image-noise floor) the exploration saw
            a path-dependent event (a buckled cable snapping through, a slip) that the linear fit would read
            as a response, and it is repeated from where the object now is, its samples alone giving ``J(0)``.
        exploration_return_tol: See ``exploration_retries``; a float > 0.
        median_window: Odd int >= 1; default 1 (off). With ``w > 1`` every step first replaces the features
            and the commanded displacement by their per-component medians over the last ``w`` steps (fewer at
            the episode start), and everything downstream (``e1``, the derivative filters, the exploration fit,
            the estimator, the law) reads those: a single-frame spike of a log-Hu feature (an invariant
            crossing zero; up to 0.1 on the deformables) is removed, at a delay of ``(w - 1) / 2`` steps that
            the displacement's median shares, so the matched filter pair stays matched.
        hold_lead: Seconds (>= 0) of the hold band's lead; default 0.3 (``HOLD_LEAD``): the policy also enters the hold
            once the low-passed error extrapolated ``hold_lead`` ahead along the filtered feature rate,
            ``||e1_f + hold_lead * sdot||``, is within ``hold_band`` while ``||e1_f|| <= release_band``. A
            deformable object lags its grasp and goes on moving for a while after the grippers stop, so a law
            that stops only once the error is in the band overshoots it; 0 turns the lead off.
        rotation_weight: Weight (> 0) of the two angular axes in the pseudo-inverse's metric ``L_w`` (see the
            module docstring); default 1.
        hold_band: The hold band on the low-passed ``||e1||`` (see the module docstring), >= 0: hold below
            ``hold_band``; default 0.018 (:meth:`from_env`: 0.6 times the env's ``success_tolerance``).
        release_band: Resume above ``release_band >= hold_band``; default 0.027 (:meth:`from_env`: 0.9 times
            the env's ``success_tolerance``); ``hold_band = release_band = 0`` disables the band.
        slew_rate: Largest change of each velocity component per second, in units of its limit (1/s, >= 0);
            default 0 (off).
        stall_hold: Seconds (>= 0) without progress after which the policy also holds inside ``stall_band``;
            default 1 (``STALL_HOLD``; 0 turns the rule off). Progress: the low-passed ``||e1||`` falling below
            98 % (``STALL_PROGRESS``) of its smallest value since the law started or last resumed. An error
            stalled inside the tolerance but above ``hold_band`` then stops the law instead of leaving it to act
            on its estimate there.
        stall_band: The stall rule's band (>= 0, at most ``release_band``); default None: the midpoint of
            ``hold_band`` and ``release_band`` (0.0225 by default), so a stalled hold keeps a hysteresis margin.
        return_ratio: The return rule (see the module docstring): return home once the low-passed ``||e1||``
            exceeds ``return_ratio`` (>= 1) times its smallest value of the law and ``return_band``; default 0
            (off; :class:`~baselines.controllers.RLS` and :class:`~baselines.controllers.LKF`: 2).
        return_band: The return rule's floor on the low-passed ``||e1||`` (>= 0); default 0.045 (:meth:`from_env`:
            1.5 times the env's ``success_tolerance``), so an error inside the tolerance never triggers it.
        return_limit: Returns per episode, an int >= 0; default 2.
        grasp_closure: None (default: off) or the object's
            :class:`~shapeservo_gym.sim.objects.GraspClosure` (the box, the wallet; :meth:`from_env` sets it,
            see ``closure_guard`` there): the **grasp-closure guard** of :mod:`.grasp_closure` replaces every
            velocity of the law (and of the return rule) by the nearest one in the pseudo-inverse's metric
            that the two rigid grasps allow, ``A u' = -closure_gain c``, with the gripper poses read from
            ``observation["observation"]`` (the exploration's strokes are left as they are). Needs ``workspace``.
        closure_gain: Rate (1/s, >= 0) at which the guard brings the closure residual back to zero; default 1.
        workspace: ``(W, H)`` (m), the camera's table area that normalises the observed gripper poses; needed
            with ``grasp_closure``.
        goal_ramp: Seconds (>= 0) of the **goal ramp**; default 0 (off). The law servos on the reference
            ``s_ref(k) = s_d + max(0, 1 - (k - k0) dt / goal_ramp) (s(k0) - s_d)``, which moves in a straight
            line in feature space from the features ``s(k0)`` at the law's first step ``k0`` to the goal ``s_d``
            in ``goal_ramp`` seconds, so ``e1 = s - s_ref`` (and every rule on it) starts near zero and the law
            follows the reference instead of jumping at the whole error; the hold band, the stall rule and the
            return rule wait for the reference to arrive. Measured on the cable's hard goals
            (``docs/design_notes.md``, "A goal ramp"); off by default.

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number, a non-real array).
        ValueError: if a value is out of its range, not finite, of the wrong shape, or not one of the choices.

    """

    #: Whether ``_update_estimate`` also runs while the policy holds (the visual-servoing laws' lagged-response
    #: model learns from the object's settling then; every other law freezes its adaptation in the hold band).
    _adapt_while_holding = False

    def __init__(
        self,
        *,
        n_features: int = N_FEATURES,
        control_dt: float = DEFAULT_CONTROL_DT,
        velocity_limits: np.ndarray | tuple[float, ...] = DEFAULT_VELOCITY_LIMITS,
        exploration_amplitude: float = 1.0,
        exploration_steps: int = 3,
        exploration_pause: int = 0,
        initial_jacobian: np.ndarray | None = None,
        damping: float = 0.05,
        pinv_rcond: float = 0.0,
        exploration_basis: str = "dual",
        derivative_tau: float = 0.2,
        jump_threshold: float | None = None,
        hold_band: float = HOLD_FRACTION * DEFAULT_SUCCESS_TOLERANCE,
        release_band: float = RELEASE_FRACTION * DEFAULT_SUCCESS_TOLERANCE,
        slew_rate: float = 0.0,
        stall_hold: float = STALL_HOLD,
        stall_band: float | None = None,
        hold_lead: float = HOLD_LEAD,
        rotation_weight: float = ROTATION_WEIGHT,
        exploration_fit: str = "global",
        exploration_shrink: float = 0.0,
        exploration_retries: int = 0,
        exploration_return_tol: float = 0.02,
        median_window: int = 1,
        return_ratio: float = 0.0,
        return_band: float = RETURN_FRACTION * DEFAULT_SUCCESS_TOLERANCE,
        return_limit: int = RETURN_LIMIT,
        grasp_closure: GraspClosure | None = None,
        closure_gain: float = CLOSURE_GAIN,
        workspace: tuple[float, float] | None = None,
        goal_ramp: float = 0.0,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        self.control_dt = check_real(control_dt, "control_dt", low=0.0, low_open=True)
        limits = real_array(velocity_limits, "velocity_limits", shape=(N_INPUTS,))
        if not np.all(limits > 0):
            raise ValueError(f"velocity_limits must be positive, got {limits!r}")
        self.velocity_limits = limits
        self.exploration_amplitude = check_real(
            exploration_amplitude, "exploration_amplitude", low=0.0, high=1.0, low_open=True
        )
        self.exploration_steps = check_int(exploration_steps, "exploration_steps", low=0)
        self.exploration_pause = check_int(exploration_pause, "exploration_pause", low=0)
        if initial_jacobian is not None:
            J0 = real_array(initial_jacobian, "initial_jacobian", shape=(self.n_features, N_INPUTS)).copy(order="K")
            self.initial_jacobian: np.ndarray | None = J0
        else:
            if self.exploration_steps == 0:
                raise ValueError("exploration_steps=0 needs an initial_jacobian")
            self.initial_jacobian = None
        self.damping = check_real(damping, "damping", low=0.0)
        self.pinv_rcond = check_real(pinv_rcond, "pinv_rcond", low=0.0, high=1.0, high_open=True)
        self.exploration_basis = check_choice(exploration_basis, "exploration_basis", EXPLORATION_BASES)
        self.exploration_fit = check_choice(exploration_fit, "exploration_fit", EXPLORATION_FITS)
        self.exploration_shrink = check_real(exploration_shrink, "exploration_shrink", low=0.0)
        self.exploration_retries = check_int(exploration_retries, "exploration_retries", low=0)
        self.median_window = check_int(median_window, "median_window", low=1)
        if self.median_window % 2 == 0:
            raise ValueError(f"median_window must be odd, got {median_window!r}")
        self.exploration_return_tol = check_real(
            exploration_return_tol, "exploration_return_tol", low=0.0, low_open=True
        )
        self.derivative_tau = check_real(derivative_tau, "derivative_tau", low=0.0)
        self._alpha = lowpass_alpha(self.control_dt, self.derivative_tau)
        self.jump_threshold = (
            None if jump_threshold is None else check_real(jump_threshold, "jump_threshold", low=0.0, low_open=True)
        )
        self.hold_band = check_real(hold_band, "hold_band", low=0.0)
        self.release_band = check_real(release_band, "release_band", low=0.0)
        self.slew_rate = check_real(slew_rate, "slew_rate", low=0.0)
        self.stall_hold = check_real(stall_hold, "stall_hold", low=0.0)
        self.stall_band = (
            0.5 * (self.hold_band + self.release_band)
            if stall_band is None
            else check_real(stall_band, "stall_band", low=0.0)
        )
        self._stall_steps = int(round(self.stall_hold / self.control_dt))
        self.hold_lead = check_real(hold_lead, "hold_lead", low=0.0)
        self.goal_ramp = check_real(goal_ramp, "goal_ramp", low=0.0)
        self.return_ratio = check_real(return_ratio, "return_ratio", low=0.0)
        if 0.0 < self.return_ratio < 1.0:
            raise ValueError(f"return_ratio must be 0 (off) or >= 1, got {return_ratio!r}")
        self.return_band = check_real(return_band, "return_band", low=0.0)
        self.return_limit = check_int(return_limit, "return_limit", low=0)
        self.rotation_weight = check_real(rotation_weight, "rotation_weight", low=0.0, low_open=True)
        if grasp_closure is not None and not isinstance(grasp_closure, GraspClosure):
            raise TypeError(f"grasp_closure must be a GraspClosure or None, got {type(grasp_closure).__name__}")
        self.grasp_closure = grasp_closure
        self.closure_gain = check_real(closure_gain, "closure_gain", low=0.0)
        if workspace is not None:
            size = real_array(workspace, "workspace", shape=(2,))
            if not np.all(size > 0):
                raise ValueError(f"workspace must be two positive sizes (m), got {workspace!r}")
            workspace = (float(size[0]), float(size[1]))
        elif grasp_closure is not None:
            raise ValueError("grasp_closure needs the workspace (W, H) that normalises the observed gripper poses")
        self.workspace = workspace
        # the metric of the pseudo-inverse: L_w = diag(limits) with the angular axes times rotation_weight
        self._pinv_scale = limits * np.where(np.arange(N_INPUTS) % 3 == 2, self.rotation_weight, 1.0)
        if self.release_band < self.hold_band:
            raise ValueError(f"release_band ({release_band!r}) must be >= hold_band ({hold_band!r})")
        if self.stall_band > self.release_band:
            raise ValueError(f"stall_band ({stall_band!r}) must be <= release_band ({release_band!r})")
        self._schedule = self._exploration_schedule()
        # the closure guard: the gripper poses of this step's observation (set by predict) and, on the steps the law
        # runs, (c, A) at them
        self._poses: np.ndarray | None = None
        self._closure: tuple[np.ndarray, np.ndarray] | None = None
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_env(
        cls,
        env: Any,
        object_defaults: bool = True,
        jacobian_prior: bool | None = None,
        closure_guard: bool | None = None,
        **kwargs: Any,
    ) -> ShapeServoController:
        """Build from the env's feature dimension, control period, velocity limits and success tolerance only.

        ``n_features`` is ``env.observation_space["achieved_goal"].shape[0]`` (10 when the env has no
        observation space, as a bare stand-in); ``env.unwrapped.control_dt`` and ``velocity_limits`` set the
        loop; the hold and release bands default to 0.6 and 0.9 times ``env.unwrapped.success_tolerance``
        (a task parameter a user knows, not simulator state; the feature set's by default).
        ``object_defaults`` (default True): the exploration options tuned for ``env.unwrapped.object_name``
        (:data:`baselines.controllers.object_defaults.OBJECT_DEFAULTS`: the object the user chose, like an
        env id's hyperparameters in rl-zoo3), under the options passed here; False: the generic defaults.
        ``jacobian_prior``: True starts from the prior ``J(0)`` of the env's object and feature set
        (:mod:`baselines.controllers.jacobian_priors`: the mean quasi-static Jacobian at the start of tuning
        tasks, measured offline) instead of exploring, exclusive with ``initial_jacobian``
        (:class:`~baselines.controllers.LKF` also takes the prior's block covariance as its
        ``initial_covariance``); False explores;
        None (the default): the object's entry in ``OBJECT_DEFAULTS`` decides (False without one, with
        ``object_defaults=False``, with an ``initial_jacobian``, or where the table has no prior for the env's
        feature set with its parameters).
        ``closure_guard``: True turns on the grasp-closure guard (``grasp_closure``) where the env's object
        imposes a closure (:func:`shapeservo_gym.sim.objects.grasp_closure` of ``env.unwrapped.preset``: the
        box, the wallet; elsewhere it does nothing), reading the gripper poses of the observation; False
        leaves it off; None (the default): :data:`CLOSURE_GUARD`. It needs ``observation["observation"]``:
        with ``obs_mode="pixels"`` True raises and None leaves it off.
        """
        base = env.unwrapped
        if not isinstance(object_defaults, bool):
            raise TypeError(f"object_defaults must be a bool, got {object_defaults!r}")
        if closure_guard is not None and not isinstance(closure_guard, bool):
            raise TypeError(f"closure_guard must be a bool or None, got {closure_guard!r}")
        for key, value in cls._closure_options(env, closure_guard).items():
            kwargs.setdefault(key, value)
        tuned = tuned_for_object(getattr(base, "object_name", None)) if object_defaults else {}
        prior_by_default = bool(tuned.pop("jacobian_prior", False))
        for key, value in tuned.items():
            kwargs.setdefault(key, value)
        feature_set = getattr(base, "feature_set", None)
        prior_key = (
            getattr(base, "object_name", None),
            str(getattr(feature_set, "name", getattr(base, "features", "moments"))),
            getattr(feature_set, "params", None),
        )
        if jacobian_prior is None:
            jacobian_prior = prior_by_default and kwargs.get("initial_jacobian") is None and has_prior(*prior_key)
        if not isinstance(jacobian_prior, bool):
            raise TypeError(f"jacobian_prior must be a bool, got {jacobian_prior!r}")
        if jacobian_prior:
            if kwargs.get("initial_jacobian") is not None:
                raise TypeError("pass initial_jacobian or jacobian_prior=True, not both")
            kwargs["initial_jacobian"] = prior_jacobian(*prior_key)
            for key, value in cls._prior_options(*prior_key).items():
                kwargs.setdefault(key, value)
        tol = float(getattr(base, "success_tolerance", DEFAULT_SUCCESS_TOLERANCE))
        kwargs.setdefault("hold_band", HOLD_FRACTION * tol)
        kwargs.setdefault("release_band", RELEASE_FRACTION * tol)
        kwargs.setdefault("return_band", RETURN_FRACTION * tol)
        return cls(
            n_features=env_feature_dim(env),
            control_dt=float(base.control_dt),
            velocity_limits=np.asarray(base.velocity_limits, dtype=np.float64),
            **kwargs,
        )

    @staticmethod
    def _closure_options(env: Any, closure_guard: bool | None) -> dict[str, Any]:
        """``grasp_closure`` and ``workspace`` for :meth:`from_env`'s ``closure_guard`` (empty when it is off)."""
        base = env.unwrapped
        wanted = CLOSURE_GUARD if closure_guard is None else closure_guard
        preset = getattr(base, "preset", None)
        closure = grasp_closure(preset) if wanted and preset is not None else None
        if closure is None:
            return {}
        space = getattr(env, "observation_space", None)
        if space is None or "observation" not in getattr(space, "spaces", {}):
            if closure_guard:
                raise ValueError(
                    "closure_guard=True reads the gripper poses of observation['observation'], which "
                    "this env's observations lack (obs_mode='pixels')"
                )
            return {}
        camera = base.camera_config
        return {"grasp_closure": closure, "workspace": (float(camera.width_m), float(camera.height_m))}

    @classmethod
    def _prior_options(cls, object_name: str | None, features: str, params: Any) -> dict[str, Any]:
        """Options a law takes from the prior's table beside ``J(0)`` (``from_env``, ``jacobian_prior``); none here."""
        return {}

    def _exploration_schedule(self) -> np.ndarray:
        """The (6 (4 n + 3 P), 6) exploratory velocities (SI), or an empty array without exploration."""
        n, rest = self.exploration_steps, np.zeros(self.exploration_pause)
        if self.initial_jacobian is not None or n == 0:
            return np.zeros((0, N_INPUTS))
        stroke = np.concatenate((np.ones(n), rest, -np.ones(2 * n), rest, np.ones(n), rest))
        if self.exploration_basis == "axes":
            directions = np.eye(N_INPUTS)
        else:  # "dual": common (both grippers alike) and differential (opposite) motion per axis
            half = N_INPUTS // 2
            directions = np.zeros((N_INPUTS, N_INPUTS))
            for j in range(half):
                directions[2 * j, [j, j + half]] = (1.0, 1.0)
                directions[2 * j + 1, [j, j + half]] = (1.0, -1.0)
        rows = [np.outer(stroke, d * self.exploration_amplitude * self.velocity_limits) for d in directions]
        return np.concatenate(rows)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the episode: exploration restarts, filters and estimates are cleared."""
        self.step_count = 0
        self._explore_from = 0  # step at which the current exploration started
        self._retries_left = self.exploration_retries
        self._goal: np.ndarray | None = None
        self._s_prev: np.ndarray | None = None
        self._r = np.zeros(N_INPUTS)  # commanded displacement since the episode start
        self._history: list[np.ndarray] = []  # the last median_window [s, r] (median_window > 1)
        self._u1 = np.zeros(N_INPUTS)  # u_{k-1}
        # derivative filter states for x = [s, r] (n + 6): last sample, first and second derivative
        p = self.n_features
        self._x_last: np.ndarray | None = None
        self._d1 = np.zeros(p + N_INPUTS)
        self._d1_last = np.zeros(p + N_INPUTS)
        self._d2 = np.zeros(p + N_INPUTS)
        self._explore_s: list[np.ndarray] = []
        self._explore_r: list[np.ndarray] = []
        self._J = np.zeros((p, N_INPUTS))
        # the goal ramp: s(k0) and k0, set at the law's first step; None again once the reference has arrived
        self._ramp_s0: np.ndarray | None = None
        self._ramp_k0 = 0
        self._controlling = False
        self._e1_f: np.ndarray | None = None  # low-passed e1 (the hold decision)
        self.holding = False
        self._best_err = np.inf  # the stall rule: the smallest low-passed ||e1|| since the law (re)started
        self._best_step = 0
        # the return rule: home (the displacement at the smallest low-passed ||e1|| of the law), a return under way
        self._home_err = np.inf
        self._home_r = np.zeros(N_INPUTS)
        self.returning = False
        self.returns_left = self.return_limit
        # signals of the current step (see module docstring)
        self.e1 = np.zeros(p)
        self.ds = np.zeros(p)
        self.dr = np.zeros(N_INPUTS)
        self.sdot = np.zeros(p)
        self.sddot = np.zeros(p)
        self.u_f = np.zeros(N_INPUTS)
        self.udot = np.zeros(N_INPUTS)
        self.e2 = np.zeros(p)  # sdot - J u_f with the J of the previous step
        self._reset_law()

    def _reset_law(self) -> None:
        """Clear the subclass's own state (called by :meth:`reset`)."""

    @property
    def jacobian(self) -> np.ndarray:
        """The current estimate ``J_hat`` (n, 6), a copy (zeros before initialisation)."""
        return self._J.copy()

    @property
    def last_velocity(self) -> np.ndarray:
        """The velocity (SI, (6,)) commanded by the last ``predict``, as the env applies it."""
        return self._u1.copy()

    @property
    def exploration_length(self) -> int:
        """Control steps of the exploration schedule, ``6 (4 exploration_steps + 3 exploration_pause)`` (0 with
        an ``initial_jacobian``): the first step of the law, unless an exploration is repeated.
        """
        return len(self._schedule)

    @property
    def is_exploring(self) -> bool:
        """True while the exploratory motions of the Jacobian initialisation run."""
        return not self._controlling

    # ------------------------------------------------------------------ predict
    def _read(self, observation: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        if not isinstance(observation, Mapping):
            raise TypeError("observation must be a dict with 'achieved_goal' and 'desired_goal'")
        out = []
        batched = False
        for key in ("achieved_goal", "desired_goal"):
            if key not in observation:
                raise ValueError(f"observation is missing {key!r}")
            v = real_array(observation[key], f"observation[{key!r}]")
            p = self.n_features
            if v.shape == (1, p):
                v, batched = v[0], True
            if v.shape != (p,):
                raise ValueError(f"observation[{key!r}] must have {p} components, got shape {v.shape}")
            out.append(v)
        return out[0], out[1], batched

    def predict(
        self,
        observation: Mapping[str, np.ndarray],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Return ``(action, state)``: the next normalised action in ``[-1, 1]^6`` (float32).

        ``observation`` is the env's dict (unbatched, or a batch of one: the action then has shape
        (1, 6)); ``episode_start`` True (or ``[True]``) resets first, as does a new ``desired_goal``.
        ``state`` is passed through; ``deterministic`` is ignored (the laws are deterministic).
        """
        s, s_d, batched = self._read(observation)
        if self.grasp_closure is not None:
            self._poses = self._read_poses(observation)
        action = self._step(s, s_d, episode_start, None)
        return (action[None, :] if batched else action), state

    def _read_poses(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The gripper poses (2, 3) (m, rad) of ``observation["observation"]`` (the closure guard's input)."""
        if "observation" not in observation:
            raise ValueError("the grasp-closure guard reads the gripper poses of observation['observation'], missing")
        v = real_array(observation["observation"], "observation['observation']").reshape(-1)
        p = self.n_features
        if v.shape != (p + N_INPUTS,):
            raise ValueError(
                f"observation['observation'] must have {p + N_INPUTS} components (features, then 6 gripper pose "
                f"values), got {v.shape[0]}"
            )
        return poses_from_observation(v[p:], self.workspace)

    def observe(
        self, observation: Mapping[str, np.ndarray], velocity: np.ndarray, episode_start: Any = None
    ) -> np.ndarray:
        """Like :meth:`predict`, but the velocity ``u_k`` (SI, (6,)) is imposed from outside.

        Filters and the Jacobian estimate are updated from the observation exactly as in
        :meth:`predict` (during the exploration steps the samples feed the
        least-squares ``J(0)``, whatever the imposed motion); the control law is not evaluated. This
        is the open-loop mode of the Jacobian-estimation study (paper Sect. VI-B, a prescribed
        trajectory ``r(t)``). Returns the action the env should receive for ``velocity``.
        """
        s, s_d, _ = self._read(observation)
        u = real_array(velocity, "velocity", shape=(N_INPUTS,))
        return self._step(s, s_d, episode_start, u)

    def _step(self, s: np.ndarray, s_d: np.ndarray, episode_start: Any, u_ext: np.ndarray | None) -> np.ndarray:
        # Finite but absurd inputs may overflow inside a law; the result is then rejected (zero
        # velocity, previous J) instead of raising.
        with np.errstate(all="ignore"):
            return self._step_unguarded(s, s_d, episode_start, u_ext)

    def _step_unguarded(
        self, s: np.ndarray, s_d: np.ndarray, episode_start: Any, u_ext: np.ndarray | None
    ) -> np.ndarray:
        if self._is_new_episode(s, s_d, episode_start):
            self.reset()
        self._goal = s_d
        r = self._r
        if self.median_window > 1:
            self._history = [*self._history[1 - self.median_window :], np.concatenate((s, r))]
            x = np.median(np.asarray(self._history), axis=0)
            s, r = x[: self.n_features], x[self.n_features :]
        self._observe(s, self._reference(s_d), r)
        if self.step_count - self._explore_from == len(self._schedule) and self._explore_again(s):
            self._explore_from = self.step_count
            self._explore_s, self._explore_r = [], []
        if self.step_count - self._explore_from < len(self._schedule):
            self._explore_s.append(s)
            self._explore_r.append(r.copy())
            u = self._schedule[self.step_count - self._explore_from] if u_ext is None else u_ext
        else:
            # the hold band acts in closed loop only: an imposed motion (observe) keeps the estimator on
            holding = self._update_hold() and u_ext is None
            if not self._controlling:
                self._start_control(s, r)
            elif not holding or self._adapt_while_holding:
                self._update_estimate()
            if u_ext is not None:
                u = u_ext
            elif holding:
                u = np.zeros(N_INPUTS)
            else:
                self._closure = self._closure_at_poses()
                u = self._return_velocity(r)
                if u is None:
                    u = self._control()
                if self._closure is not None:
                    u = guard_closure(u, *self._closure, self.closure_gain, self._pinv_scale)
        action = self._output(u)
        self.step_count += 1
        return action

    def _reference(self, s_d: np.ndarray) -> np.ndarray:
        """The goal the law servos on: ``s_d``, or the goal ramp's moving reference (``goal_ramp``)."""
        if self._ramp_s0 is None:
            return s_d
        share = 1.0 - (self.step_count - self._ramp_k0) * self.control_dt / self.goal_ramp
        if share > 0.0:
            return s_d + share * (self._ramp_s0 - s_d)
        # arrived: from here the stall and the return rules measure from the goal itself
        self._ramp_s0 = None
        self._best_err, self._best_step = np.inf, self.step_count
        self._home_err = np.inf
        return s_d

    def _closure_at_poses(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The closure residual ``c`` and its Jacobian ``A`` at the observed gripper poses (None: no guard)."""
        if self.grasp_closure is None or self._poses is None:
            return None
        return self.grasp_closure.residual(self._poses), self.grasp_closure.jacobian(self._poses)

    def _explore_again(self, s: np.ndarray) -> bool:
        """At the end of an exploration: True (one retry used) if the features did not come back."""
        if self._retries_left <= 0 or not self._explore_s:
            return False
        if float(np.linalg.norm(s - self._explore_s[0])) <= self.exploration_return_tol:
            return False
        self._retries_left -= 1
        return True

    def _is_new_episode(self, s: np.ndarray, s_d: np.ndarray, episode_start: Any) -> bool:
        if episode_start is not None and bool(np.any(episode_start)):
            return True
        if self._goal is not None and not np.array_equal(s_d, self._goal):
            return True
        return bool(
            self.jump_threshold is not None
            and self._s_prev is not None
            and np.linalg.norm(s - self._s_prev) > self.jump_threshold
        )

    def _observe(self, s: np.ndarray, s_d: np.ndarray, r: np.ndarray) -> None:
        """Update ``e1``, ``ds``, ``dr`` and the matched derivative filters on ``[s, r]``."""
        self.e1 = s - s_d
        if self.median_window == 1:
            self.dr = self._u1 * self.control_dt
        else:  # the change of the median displacement, matched to that of the median features
            self.dr = np.zeros(N_INPUTS) if self._x_last is None else r - self._x_last[self.n_features :]
        x = np.concatenate((s, r))
        if self._x_last is None:
            self.ds = np.zeros(self.n_features)
        else:
            a, dt = self._alpha, self.control_dt
            self.ds = s - self._s_prev
            self._d1_last = self._d1
            self._d1 = self._d1 + a * ((x - self._x_last) / dt - self._d1)
            self._d2 = self._d2 + a * ((self._d1 - self._d1_last) / dt - self._d2)
        self._x_last = x
        self._s_prev = s
        p = self.n_features
        self.sdot, self.u_f = self._d1[:p], self._d1[p:]
        self.sddot, self.udot = self._d2[:p], self._d2[p:]

    def _update_hold(self) -> bool:
        """Hysteresis of the hold band on the low-passed error; True while holding (see the docstring)."""
        e1_f = self.e1 if self._e1_f is None else self._e1_f + self._alpha * (self.e1 - self._e1_f)
        self._e1_f = e1_f
        err = float(np.linalg.norm(e1_f))
        if self.holding:
            self.holding = err <= self.release_band
            if not self.holding:  # the law resumes: the stall rule measures progress from here
                self._best_err, self._best_step = err, self.step_count
        else:
            if err < STALL_PROGRESS * self._best_err:
                self._best_err, self._best_step = err, self.step_count
            stalled = (
                self._stall_steps > 0
                and err <= self.stall_band
                and self.step_count - self._best_step >= self._stall_steps
            )
            self.holding = err <= self.hold_band or stalled or self._lead_enters(e1_f, err)
        if self._ramp_s0 is not None:  # no hold on the goal ramp's moving reference
            self.holding = False
        return self.holding

    def _lead_enters(self, e1_f: np.ndarray, err: float) -> bool:
        """The lead of the hold: ``||e1_f + hold_lead sdot|| <= hold_band`` with ``||e1_f|| <= release_band``."""
        if self.hold_lead <= 0.0 or err > self.release_band:
            return False
        return float(np.linalg.norm(e1_f + self.hold_lead * self.sdot)) <= self.hold_band

    def _return_velocity(self, r: np.ndarray) -> np.ndarray | None:
        """The return rule (module docstring): the velocity back home, or None (the law acts)."""
        if self.return_ratio <= 0.0 or self._e1_f is None or self._ramp_s0 is not None:  # (not on the goal ramp)
            return None
        if not self.returning:
            err = float(np.linalg.norm(self._e1_f))
            if err < self._home_err:
                self._home_err, self._home_r = err, r.copy()
                return None
            if self.returns_left <= 0 or err <= max(self.return_band, self.return_ratio * self._home_err):
                return None
            self.returns_left -= 1
            self.returning = True
        gap = self._home_r - r
        if float(np.max(np.abs(gap) / self.velocity_limits)) <= self.control_dt:  # home with this step
            self.returning = False
            self.holding = self._home_err <= self.release_band
        return gap / self.control_dt

    def _start_control(self, s: np.ndarray, r: np.ndarray) -> None:
        if self.initial_jacobian is not None:
            J0 = self.initial_jacobian.copy()
            dR = np.zeros((0, N_INPUTS))
        else:
            self._explore_s.append(s)
            self._explore_r.append(r.copy())
            S = np.asarray(self._explore_s)
            R = np.asarray(self._explore_r)
            J0 = self._fit_exploration(S, R)
            dR = np.diff(R, axis=0)  # the applied per-step displacements u_k dt
        self._J = J0
        self._controlling = True
        self._explore_s, self._explore_r = [], []
        if self.goal_ramp > 0.0:  # the goal ramp starts from the features at the law's first step
            self._ramp_s0, self._ramp_k0 = s.copy(), self.step_count
        self._initialise(J0, dR)

    def _fit_exploration(self, S: np.ndarray, R: np.ndarray) -> np.ndarray:
        """``J(0)`` from the exploration's features ``S`` (m+1, n) and displacements ``R`` (m+1, 6).

        ``"global"``: ``S - mean(S)`` on ``R - mean(R)``. ``"jumps"``: the global fit, then a level shift per
        jump, ``S = J R + c + sum_j d_j 1[k > j]`` solved jointly by least squares, where a jump ``j`` is a
        step whose one-step residual ``||(s_{j+1} - s_j) - J (r_{j+1} - r_j)||`` under the global ``J`` exceeds
        ``max(JUMP_FLOOR, JUMP_FACTOR * median)`` (at most ``JUMP_SHARE`` of the steps, the largest): a
        bowed cable snapping through within a direction's strokes moves the features by a step the linear
        response cannot explain, and the global fit reads that step as response; here it is a level shift.
        Two adjacent jumps with opposite shifts remove a single-frame spike.

        ``"trend"``: the samples of direction ``j`` (its ``4 exploration_steps + 3 exploration_pause``
        steps, the closing sample in the last direction) get their own intercept and time columns,
        ``S = J R + sum_j 1_j (c_j + d_j (t - t_j))`` solved jointly by least squares (``t_j`` the
        direction's mean time). A jump between two directions changes
        neither fit (each direction's stroke pattern has zero mean); a linear drift within a direction,
        which biases the global fit (the pattern is antisymmetric in time, like the drift), leaves this one
        exact.
        """
        if self.exploration_fit == "jumps":
            return self._fit_with_jumps(S, R)
        if self.exploration_fit == "global":
            X = R - R.mean(axis=0)
            Y = S - S.mean(axis=0)
            J0 = fit_jacobian_least_squares(Y, X)
            k = self.exploration_shrink
            if k > 0.0 and len(S) > N_INPUTS + 1:
                # soft threshold at k standard errors: J_ij <- sign(J_ij) max(|J_ij| - k se_ij, 0)
                dof = len(S) - N_INPUTS - 1
                sigma2 = np.sum((Y - X @ J0.T) ** 2, axis=0) / dof  # (n,) residual variance per feature
                diag = np.diag(np.linalg.pinv(X.T @ X))  # (6,)
                se = np.sqrt(np.outer(sigma2, diag))
                J0 = np.sign(J0) * np.maximum(np.abs(J0) - k * se, 0.0)
            return J0
        m = len(S)
        block = len(self._schedule) // N_INPUTS
        which = np.minimum(np.arange(m) // block, N_INPUTS - 1)
        steps = np.arange(m, dtype=np.float64)
        columns = [R]
        for j in range(N_INPUTS):
            inside = (which == j).astype(np.float64)
            columns.append(inside[:, None])
            columns.append((inside * (steps - steps[which == j].mean()))[:, None])
        X = np.concatenate(columns, axis=1)
        coef = np.linalg.lstsq(X, S, rcond=None)[0]
        return coef[:N_INPUTS].T

    def _fit_with_jumps(self, S: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The ``"jumps"`` fit of :meth:`_fit_exploration`: the global fit with a level shift per detected jump."""
        J0 = fit_jacobian_least_squares(S - S.mean(axis=0), R - R.mean(axis=0))
        m = len(S)
        residual = np.linalg.norm(np.diff(S, axis=0) - np.diff(R, axis=0) @ J0.T, axis=1)  # (m-1,) one-step
        jumps = np.flatnonzero(residual > max(JUMP_FLOOR, JUMP_FACTOR * float(np.median(residual))))
        if jumps.size == 0:
            return J0
        limit = max(1, int(JUMP_SHARE * m))
        if jumps.size > limit:  # the largest residuals, in time order
            jumps = np.sort(jumps[np.argsort(residual[jumps])[::-1][:limit]])
        # sample k >= j + 1 lies after the jump between samples j and j + 1
        steps = (np.arange(m)[:, None] > jumps[None, :]).astype(np.float64)
        A = np.concatenate((R, steps, np.ones((m, 1))), axis=1)
        return np.linalg.lstsq(A, S, rcond=None)[0][:N_INPUTS].T

    def _output(self, u: np.ndarray) -> np.ndarray:
        """Saturate (uniform scaling), convert to an action and remember what the env will apply."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (N_INPUTS,) or not np.isfinite(u).all():
            u = np.zeros(N_INPUTS)
        ratio = float(np.max(np.abs(u) / self.velocity_limits))
        if ratio > 1.0:
            u = u / ratio
        if self.slew_rate > 0.0 and self._controlling:
            step = self.slew_rate * self.control_dt * self.velocity_limits
            u = self._u1 + np.clip(u - self._u1, -step, step)
        action = velocity_to_action(u, self.velocity_limits)
        applied = action.astype(np.float64) * self.velocity_limits
        self._u1 = applied
        self._r = self._r + applied * self.control_dt
        return action

    # ------------------------------------------------------------------ subclass hooks
    def _initialise(self, J0: np.ndarray, dR: np.ndarray) -> None:
        """Start the estimator from ``J0``; ``dR`` holds the exploratory per-step displacements."""

    def _update_estimate(self) -> None:
        """Update ``self._J`` from this step's signals (called on every control step but the first)."""

    def _control(self) -> np.ndarray:
        """The velocity command ``u_k`` (SI, unsaturated) from this step's signals."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers for the laws
    def _pinv(self, b: np.ndarray) -> np.ndarray:
        """``J^+ b`` in the weighted metric: ``L_w (J L_w)^+ b``, ``L_w`` the limits, rotations x the weight."""
        lim = self._pinv_scale
        if self._closure is not None:  # within the motions the grasps allow (the closure guard)
            N = allowed_basis(self._closure[1], lim)
            return lim * (N @ damped_pinv_solve((self._J * lim) @ N, b, self.damping, self.pinv_rcond))
        return lim * damped_pinv_solve(self._J * lim, b, self.damping, self.pinv_rcond)

    def _set_jacobian(self, J: np.ndarray) -> None:
        """Accept a new estimate only if it is finite (keeps ``J`` NaN-free)."""
        if np.isfinite(J).all():
            self._J = J

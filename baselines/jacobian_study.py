"""Jacobian estimation study (paper Sect. VI-B, Fig. 3/9).

Every estimator sees the same slow, smooth, prescribed gripper trajectory ``r(t)``: after its own
exploratory initialisation (Algorithm 1 line 2, identical for all four), the velocity is imposed
(``controller.observe``) and only the estimate runs. Scored per step: ``T1 = ||s - s_hat||`` with
``s_hat`` integrated from ``J_hat u`` (eq40-41, restarted at the end of the initialisation),
``||e2|| = ||(s_{k+1} - s_k)/dt - J_hat u_k||`` (unfiltered), and every ``oracle_every`` steps the
relative error ``||J_hat - J_true||_F / ||J_true||_F`` against the environment's oracle
(``deformation_jacobian(method="quasi_static")`` by default: probes settled before they are read).

:func:`oracle_repeatability` measures how well that oracle is defined: on a few task starts per object
(and the same states after ``moving_steps`` of the prescribed motion) it compares the quasi-static oracle
between two probe sizes and two settle lengths, and against the one-step ``"dynamic"`` oracle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.controllers import CONTROLLERS
from baselines.markdown import md_table
from baselines.reporting import POLICY_COLORS, subplots
from shapeservo_gym import metrics
from shapeservo_gym.validation import check_choice, check_int, check_real


def prescribed_velocity(t: float, limits: np.ndarray) -> np.ndarray:
    """A slow smooth two-gripper motion (SI): sinusoids at 0.10-0.25 Hz, 30-40 % of the limits."""
    w = 2.0 * np.pi * np.array([0.10, 0.15, 0.12, 0.22, 0.18, 0.25])
    amp = np.array([0.35, 0.3, 0.4, 0.35, 0.3, 0.4])
    phase = np.array([0.0, 1.0, 2.0, 0.5, 1.5, 2.5])
    return amp * limits * np.sin(w * t + phase)


def run_study(
    env_id: str = "ShapeServo/ElasticCable-v1",
    seed: int = 0,
    duration: float = 12.0,
    oracle_every: int = 10,
    controllers: list[str] | None = None,
    oracle_method: str = "quasi_static",
) -> dict[str, dict[str, Any]]:
    """Run every estimator on the same prescribed trajectory; return per-method curves.

    ``oracle_method`` is passed to ``deformation_jacobian(method=...)`` (its other arguments at their
    defaults) for the relative Jacobian error.

    Args:
        env_id: The env.
        seed: The task seed of ``env.reset``.
        duration: Length (s, > 0) of the prescribed motion after the initialisation.
        oracle_every: Steps (an int >= 1) between two comparisons with the oracle.
        controllers: Names of :data:`baselines.controllers.CONTROLLERS` (None or empty: all four).
        oracle_method: The oracle's ``method``.

    Returns:
        Controller name -> ``{"t", "T1", "e2", "oracle_t", "rel_error"}`` curves.

    Raises:
        TypeError: if ``duration`` is not a real number, ``oracle_every`` not an int or a name not a str.
        ValueError: if ``duration`` or ``oracle_every`` is out of range or a name unknown.
    """
    duration = check_real(duration, "duration", low=0.0, low_open=True)
    oracle_every = check_int(oracle_every, "oracle_every", low=1)
    names = [check_choice(name, "controllers", CONTROLLERS) for name in controllers or list(CONTROLLERS)]
    out = {}
    for name in names:
        env = gym.make(env_id, max_episode_steps=1_000_000)
        unwrapped = env.unwrapped
        # the paper's procedure (Sect. VI-B): J(0) from the controller's own exploration, never an object's prior
        policy = CONTROLLERS[name].from_env(env, jacobian_prior=False)
        obs, _ = env.reset(seed=seed)
        dt, limits = unwrapped.control_dt, unwrapped.velocity_limits
        while True:  # the initialisation: the controller's own exploratory motions
            action, _ = policy.predict(obs)
            obs, *_ = env.step(action)
            if not policy.is_exploring:
                break
        feats, vels, jacs, rel_err, times = [obs["achieved_goal"].astype(np.float64)], [], [], [], []
        steps = int(round(duration / dt))
        for k in range(steps):
            u = prescribed_velocity(k * dt, limits)
            action = policy.observe(obs, u)
            jacs.append(policy.jacobian)  # J_hat_k, used to predict s_{k+1}
            obs, _, terminated, _, info = env.step(action)
            vels.append(info["velocity"])
            feats.append(obs["achieved_goal"].astype(np.float64))
            if k % oracle_every == 0:
                oracle = unwrapped.deformation_jacobian(method=oracle_method)
                rel_err.append(metrics.relative_jacobian_error(jacs[-1], oracle))
                times.append(k * dt)
            if info["failure"] is not None:
                raise RuntimeError(f"{name}: the prescribed motion failed ({info['failure']})")
        env.close()
        S, U, J = np.array(feats), np.array(vels), np.array(jacs)
        out[name] = {
            "t": np.arange(len(S)) * dt,
            "T1": metrics.t1_curve(S, U, J, dt),
            "e2": metrics.e2_norm(S, U, J, dt),
            "oracle_t": np.array(times),
            "rel_error": np.array(rel_err),
        }
    return out


def summary_table(curves: dict[str, dict[str, Any]]) -> str:
    """Markdown: mean and final T1, mean ||e2||, median relative Jacobian error."""
    return md_table(
        ["estimator", "mean T1", "final T1", "mean ‖e2‖ (1/s)", "median ‖J_hat - J‖/‖J‖"],
        [
            [name, f"{c['T1'].mean():.4f}", f"{c['T1'][-1]:.4f}", f"{c['e2'].mean():.3f}",
             f"{np.median(c['rel_error']):.3f}"]
            for name, c in curves.items()
        ],
    )  # fmt: skip


def plot_curves(curves: dict[str, dict[str, Any]], env_id: str, path: Path) -> None:
    """Fig. 3/9: T1, ||e2|| and the relative error to the oracle over time."""
    fig, axes = subplots(1, 3, figsize=(14, 3.8))
    for name, c in curves.items():
        color = POLICY_COLORS.get(name)
        axes[0].plot(c["t"], c["T1"], label=name, color=color)
        e2 = np.convolve(c["e2"], np.ones(15) / 15, mode="same")
        axes[1].plot(c["t"][:-1], e2, label=name, color=color)
        axes[2].plot(c["oracle_t"], c["rel_error"], "o-", ms=3, label=name, color=color)
    axes[0].set_title("T1 = ||s - s_hat|| (eq40)")
    axes[1].set_title("||e2|| (0.5 s moving average)")
    axes[2].set_title("||J_hat - J_true||_F / ||J_true||_F (quasi-static oracle)")
    for ax in axes:
        ax.set_xlabel("time after initialisation (s)")
        ax.legend(fontsize=8)
    fig.suptitle(f"Jacobian estimation on a prescribed trajectory, {env_id}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


#: Comparisons of :func:`oracle_repeatability`: (key, Markdown header).
REPEATABILITY_COLUMNS = (
    ("probe", "probe 0.5 vs 1 mm"),
    ("probe_pose", "probe, s8-s10 only"),
    ("settle", "settle 90 vs 180 steps"),
    ("dynamic", "dynamic vs quasi-static"),
)


def oracle_repeatability(
    env_id: str,
    seeds: list[int] | tuple[int, ...] = (1000, 1001, 1002, 1003, 1004),
    *,
    moving_steps: int = 30,
    small_delta: float = 0.25,
    long_settle: int = 180,
) -> dict[str, Any]:
    """Relative Frobenius differences between versions of the oracle Jacobian, on task starts of ``env_id``.

    For each seed the env is reset (a task start) and, if ``moving_steps > 0``, also measured again after
    ``moving_steps`` control steps of :func:`prescribed_velocity` (a moving object, as in
    :func:`run_study`). At each state, with ``J = deformation_jacobian(method="quasi_static")`` (its
    defaults: ``delta=0.5``, ``steps=1``, ``settle_steps=90``) and
    ``rel(A, B) = metrics.relative_jacobian_error(A, B)``:

    * ``probe``: ``rel(J(delta=small_delta), J)`` (a probe of half the size by default), and
      ``probe_pose`` the same on the pose rows s8..s10 only;
    * ``settle``: ``rel(J, J(settle_steps=long_settle))``;
    * ``dynamic``: ``rel(deformation_jacobian(), J)``, the default one-step dynamic oracle.

    Returns ``{"states": n, "skipped": m, key: array of n values}``; a state whose probe leaves the view
    or fails (``RuntimeError``) is skipped and counted.

    Raises:
        TypeError: if ``moving_steps`` is not an int.
        ValueError: if ``moving_steps < 0``.
    """
    moving_steps = check_int(moving_steps, "moving_steps", low=0)
    env = gym.make(env_id)
    unwrapped = env.unwrapped
    rows: dict[str, list[float]] = {key: [] for key, _ in REPEATABILITY_COLUMNS}
    skipped = 0
    rel = metrics.relative_jacobian_error
    for seed in seeds:
        env.reset(seed=int(seed))
        for phase in ("start", "moving") if moving_steps > 0 else ("start",):
            if phase == "moving":
                dt, limits = unwrapped.control_dt, unwrapped.velocity_limits
                for k in range(moving_steps):
                    env.step(unwrapped.velocity_to_action(prescribed_velocity(k * dt, limits)))
            try:
                ref = unwrapped.deformation_jacobian(method="quasi_static")
                small = unwrapped.deformation_jacobian(small_delta, method="quasi_static")
                longer = unwrapped.deformation_jacobian(method="quasi_static", settle_steps=long_settle)
                dynamic = unwrapped.deformation_jacobian()
            except RuntimeError:
                skipped += 1
                continue
            rows["probe"].append(rel(small, ref))
            rows["probe_pose"].append(rel(small[7:], ref[7:]))
            rows["settle"].append(rel(ref, longer))
            rows["dynamic"].append(rel(dynamic, ref))
    env.close()
    out: dict[str, Any] = {key: np.array(values) for key, values in rows.items()}
    out["states"] = len(rows["probe"])
    out["skipped"] = skipped
    return out


def repeatability_table(results: dict[str, dict[str, Any]]) -> str:
    """Markdown, one row per object: median (max) of each :func:`oracle_repeatability` comparison."""
    rows = []
    for name, res in results.items():
        cells = [
            f"{np.median(res[key]):.3f} ({np.max(res[key]):.3f})" if res["states"] else "-"
            for key, _ in REPEATABILITY_COLUMNS
        ]
        states = f"{res['states']}" + (f" ({res['skipped']} skipped)" if res["skipped"] else "")
        rows.append([name, states, *cells])
    return md_table(["object", "states", *(title for _, title in REPEATABILITY_COLUMNS)], rows)

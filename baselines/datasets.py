"""Demonstration datasets: the reference controllers' episodes as Minari datasets, one per object and controller.

``shapeservo datasets`` (or ``python scripts/make_datasets.py``) runs each reference controller of
:data:`baselines.controllers.CONTROLLERS` on the **dataset seeds** (:func:`dataset_seeds`: ``3000, 3001, ...``,
apart from the reporting seeds 1000+ that every report is computed on and the tuning seeds 2000+) through the
evaluation harness (:func:`baselines.evaluation.run_episode`) and writes one Minari dataset per object and
controller, ``shapeservo/<object>/<controller>-v6`` (:func:`dataset_id`, lower case: ``shapeservo/elasticcable/
ftsmc-v6``), under Minari's root (``~/.minari/datasets``, or ``MINARI_DATASETS_PATH``, or ``root=``)::

    import minari
    data = minari.load_dataset("shapeservo/elasticcable/ftsmc-v6")
    env = data.recover_environment(eval_env=True)       # the env the episodes were recorded on
    ok = data.filter_episodes(lambda ep: ep.infos["failure"][-1] == 0)

The episodes are the evaluation protocol's: the registered env with ``terminate_on_success=False``
(:data:`baselines.evaluation.EVAL_ENV_KWARGS`), so a controller keeps servoing (and *holding*) for the whole
450 steps; that env is also the dataset's ``eval_env``. An episode ends early only on a failure. Failed
episodes are kept and marked: their last step's ``infos["failure"]`` is non-zero (:data:`FAILURE_CODES`) and
their episode metadata says ``failed``.

What each step holds (Minari's ``observations``, ``actions``, ``rewards``, ``terminations``, ``truncations`` and,
from :class:`StepData`, these ``infos``; every key at every step, reset included, with a fixed shape):

============== ============ ========== ===========================================================
key            shape        dtype      meaning
============== ============ ========== ===========================================================
shape_error    ()           float64    ``||s - s_d||`` (the env's ``info["shape_error"]``, -reward)
is_success     ()           bool       inside the tolerance, no failure
failure        ()           int64      :data:`FAILURE_CODES` (0: none)
features       (n,)         float64    the features ``s`` (n = 10 for the default feature set)
gripper_poses  (2, 3)       float64    both grippers' ``(x, y, theta)`` (m, rad)
velocity       (6,)         float64    the applied velocity after clipping (SI)
grasp_strain   (2,)         float64    grasp strain (m)
grasp_slip     (2,)         bool       grasp slip
contour        (N, 2)       float32    the contour (px); only with ``contours=True`` (off by default)
============== ============ ========== ===========================================================

Actions are float32, as the controllers return them and as the env was stepped with, so that replaying a
dataset's actions from ``reset(seed=<the episode's seed>)`` on :meth:`~minari.MinariDataset.recover_environment`
gives back its observations (the test of this module does).

Per episode metadata (``dataset.storage.get_episode_metadata([i])``): ``seed`` (the task seed, Minari's),
``held``, ``reached``, ``T_max``, ``final_error``, ``IAE`` (:func:`shapeservo_gym.metrics.summarize_episode`,
as in the reports), ``failure`` (its code), ``failed``, and Minari's reward statistics.

``ref_min_score`` / ``ref_max_score`` (for :func:`minari.get_normalized_score`: 0 is a random policy, 1 an expert):
the mean return, on the same seeds and the same env, of the uniform random policy (:class:`RandomPolicy`,
seeded with each task seed) and of the best controller of the same command (the highest mean return among the
controllers it ran on that object; all four by default). Every dataset of an object has the same two numbers.
The return is ``sum(-||s - s_d||)`` over the episode; a failure ends an episode early without a penalty, so a
policy that fails early can score above one that does not: read the scores beside ``failed``.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import minari
import numpy as np
from minari import EpisodeMetadataCallback, StepDataCallback
from minari.data_collector import EpisodeBuffer
from minari.namespace import create_namespace, list_local_namespaces
from minari.storage import get_dataset_path

import shapeservo_gym
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode
from baselines.jobs import map_jobs
from shapeservo_gym.validation import check_bool, check_int

#: ``infos["failure"]`` codes: the env's failure reason (``info["failure"]``) as an int.
FAILURE_CODES: dict[str | None, int] = {None: 0, "out_of_view": 1, "physics": 2}
#: The code of a failure reason that :data:`FAILURE_CODES` does not know (a newer env's).
OTHER_FAILURE = 99
#: Dataset seeds: episode ``i`` of every dataset is ``reset(seed=DATASET_SEED_BASE + i)``.
DATASET_SEED_BASE = 3000
MAX_EPISODES = 1000
#: The namespace of every dataset.
NAMESPACE = "shapeservo"
#: Dataset version of the ids written here; bump it when the episodes change. v1 (2026-12-24): the controllers'
#: per-object exploration (:mod:`baselines.controllers.object_defaults`) changed their sponge and box episodes;
#: v0 had been re-recorded under the same id through the earlier controller changes (the stall and return rules,
#: the lagged-response model), which from v1 on each bump the version instead. v2 (2026-12-24): the cable's
#: jump-aware exploration fit changed its episodes. v3 (2026-12-24): the hold's lead (``hold_lead``) changed
#: FTSMC's episodes on every object. v4 (2026-12-24): the prior ``J(0)`` of the cable and the beam
#: (``jacobian_prior``, :mod:`baselines.controllers.jacobian_priors`) changed every controller's episodes there.
#: v5 (2026-12-25): the grasp-closure guard (:mod:`baselines.controllers.grasp_closure`) changed every
#: controller's episodes on the wallet and the box. v6 (2026-12-25): the prior ``J(0)`` of the sponge and the
#: folder changed every controller's episodes there.
DATASET_VERSION = 6
#: The ``infos`` keys of every step (``contour`` is added with ``contours=True``).
INFO_KEYS = ("shape_error", "is_success", "failure", "features", "gripper_poses", "velocity", "grasp_strain",
             "grasp_slip")
AUTHOR = "shapeservo-gym developers"
CONTACT = "https://github.com/shapeservo/shapeservo-gym/issues"
REPOSITORY = "https://github.com/shapeservo/shapeservo-gym"
#: Name of the random reference policy (its episodes give ``ref_min_score``; they are not written).
RANDOM = "random"


def failure_code(reason: str | None) -> int:
    """The int code of a failure reason (:data:`FAILURE_CODES`; :data:`OTHER_FAILURE` for an unknown one)."""
    return FAILURE_CODES.get(reason, OTHER_FAILURE)


def dataset_seeds(n: int) -> list[int]:
    """The first ``n`` dataset seeds ``3000, 3001, ...`` (disjoint from the reporting and tuning seeds).

    Raises:
        TypeError: if ``n`` is not an int.
        ValueError: unless ``1 <= n <= 1000``.
    """
    return [DATASET_SEED_BASE + i for i in range(check_int(n, "n", low=1, high=MAX_EPISODES))]


def dataset_id(env: str, controller: str, version: int = DATASET_VERSION) -> str:
    """``shapeservo/<object>/<controller>-v<version>``, lower case: ``("ElasticCable", "FTSMC")`` ->
    ``"shapeservo/elasticcable/ftsmc-v6"``.

    Raises:
        TypeError, ValueError: ``env`` is neither an object name nor an env id.
    """
    return f"{NAMESPACE}/{shapeservo_gym.object_name(env).lower()}/{controller.lower()}-v{version}"


class StepData(StepDataCallback):
    """Minari step-data callback: the observation, action, reward and flags as they are, and ``infos`` with the
    fixed keys and shapes of the module's table (the env's ``info`` has lists, ``None`` and reset-only keys).

    Also usable with ``minari.DataCollector(env, step_data_callback=StepData, record_infos=True)`` (which needs
    Minari's ``create`` extra, JAX); :func:`record_episode` calls it the same way without.

    Args:
        contours: also keep the contour (N x 2 px, float32).
    """

    def __init__(self, contours: bool = False) -> None:
        self.contours = check_bool(contours, "contours")

    def __call__(
        self,
        env: gym.Env,
        obs: Any,
        info: dict[str, Any],
        action: Any = None,
        rew: Any = None,
        terminated: bool | None = None,
        truncated: bool | None = None,
    ) -> dict[str, Any]:
        """One step's data (reset: ``action`` and the rest None)."""
        step = super().__call__(env, obs, info, action, rew, terminated, truncated)
        step["info"] = self.infos(info)
        return step

    def infos(self, info: dict[str, Any]) -> dict[str, np.ndarray]:
        """The fixed-shape ``infos`` of one env ``info``."""
        out = {
            "shape_error": np.float64(info["shape_error"]),
            "is_success": np.bool_(info["is_success"]),
            "failure": np.int64(failure_code(info["failure"])),
            "features": np.asarray(info["features"], dtype=np.float64),
            "gripper_poses": np.asarray(info["gripper_poses"], dtype=np.float64).reshape(2, 3),
            "velocity": np.asarray(info["velocity"], dtype=np.float64).reshape(6),
            "grasp_strain": np.asarray(info["grasp_strain"], dtype=np.float64).reshape(2),
            "grasp_slip": np.asarray(info["grasp_slip"], dtype=bool).reshape(2),
        }
        if self.contours:
            out["contour"] = np.asarray(info["contour"], dtype=np.float32)
        return out


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^6`` (float32), SB3's ``predict``; :meth:`seed` before an episode."""

    name = RANDOM

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def seed(self, seed: int) -> None:
        """Restart the generator (``record_episode`` seeds it with the task seed)."""
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """A random action."""
        return self.rng.uniform(-1.0, 1.0, 6).astype(np.float32), state


class _Recorder(gym.Wrapper):
    """Feeds every reset and step through a :class:`StepData` callback into lists (actions cast to float32
    before the env sees them, so the stored action is the applied one).
    """

    def __init__(self, env: gym.Env, callback: StepData) -> None:
        super().__init__(env)
        self.callback = callback
        self.steps: list[dict[str, Any]] = []

    def reset(self, **kwargs: Any):  # noqa: D102
        obs, info = self.env.reset(**kwargs)
        self.steps = [self.callback(env=self.env, obs=obs, info=info)]
        return obs, info

    def step(self, action: Any):  # noqa: D102
        action = np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)
        obs, rew, terminated, truncated, info = self.env.step(action)
        self.steps.append(
            self.callback(env=self.env, obs=obs, info=info, action=action, rew=rew, terminated=terminated,
                          truncated=truncated)
        )
        return obs, rew, terminated, truncated, info


def _stack(items: list[Any]) -> Any:
    if isinstance(items[0], dict):
        return {k: _stack([it[k] for it in items]) for k in items[0]}
    return np.stack([np.asarray(it) for it in items])


@dataclass
class Episode:
    """One recorded episode: Minari's buffer and the harness's summary of it."""

    buffer: EpisodeBuffer
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def ret(self) -> float:
        """The undiscounted return."""
        return float(np.sum(self.buffer.rewards))

    def metadata(self) -> dict[str, Any]:
        """The episode metadata written beside it (plain types)."""
        s = self.summary
        return {
            "held": bool(s["held"]),
            "reached": bool(s["reached"]),
            "T_max": int(s["T_max"]),
            "final_error": float(s["final_error"]),
            "IAE": float(s["IAE"]),
            "failure": failure_code(s["failure"] or None),
            "failed": bool(s["failure"]),
        }


def record_episode(
    env: gym.Env,
    policy: Any,
    seed: int,
    *,
    episode_id: int | None = None,
    contours: bool = False,
    max_steps: int | None = None,
    policy_name: str = "policy",
) -> Episode:
    """Run one episode of ``policy`` from ``env.reset(seed=seed)`` through the harness and record it.

    Args:
        env: the env (the dataset's; not wrapped by anything that changes actions).
        policy: anything with SB3's ``predict``; one with ``seed(seed)`` (:class:`RandomPolicy`) is seeded with
            the task seed first.
        seed: the task seed.
        episode_id: Minari's episode id (None: the next one).
        contours: keep the contours in ``infos``.
        max_steps: cut the episode after that many steps (marked truncated), None: the env's horizon.
        policy_name: the policy's name in the summary.

    Returns:
        The :class:`Episode`.
    """
    if hasattr(policy, "seed"):
        policy.seed(seed)
    recorder = _Recorder(env, StepData(contours))
    record = run_episode(recorder, policy, seed, policy_name=policy_name, max_steps=max_steps)
    steps = recorder.steps
    terminations = [bool(s["terminated"]) for s in steps[1:]]
    truncations = [bool(s["truncated"]) for s in steps[1:]]
    if not (terminations[-1] or truncations[-1]):  # cut by max_steps: Minari's rule for an unfinished episode
        truncations[-1] = True
    buffer = EpisodeBuffer(
        id=episode_id,
        seed=seed,
        observations=_stack([s["observation"] for s in steps]),
        actions=_stack([s["action"] for s in steps[1:]]),
        rewards=[float(s["reward"]) for s in steps[1:]],
        terminations=terminations,
        truncations=truncations,
        infos=_stack([s["info"] for s in steps]),
    )
    return Episode(buffer, record.summary())


def collect(
    env_id: str,
    policy_name: str,
    seeds: Sequence[int],
    *,
    contours: bool = False,
    max_steps: int | None = None,
) -> list[Episode]:
    """Episodes of one reference controller (or :data:`RANDOM`) on ``env_id`` with the protocol's env kwargs."""
    from baselines.controllers import CONTROLLERS

    env = gym.make(env_id, **EVAL_ENV_KWARGS)
    try:
        policy = RandomPolicy() if policy_name == RANDOM else CONTROLLERS[policy_name].from_env(env)
        return [
            record_episode(env, policy, seed, episode_id=i, contours=contours, max_steps=max_steps,
                           policy_name=policy_name)
            for i, seed in enumerate(seeds)
        ]
    finally:
        env.close()


@contextlib.contextmanager
def datasets_root(root: str | Path | None) -> Iterator[Path]:
    """Point Minari at ``root`` (``MINARI_DATASETS_PATH``) inside the block; None: leave it as it is."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    if root is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")
    finally:
        if root is not None:
            if old is None:
                os.environ.pop("MINARI_DATASETS_PATH", None)
            else:
                os.environ["MINARI_DATASETS_PATH"] = old


def _code_permalink() -> str:
    """The repository at this checkout's commit when there is one, else at the package's version."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{REPOSITORY}/tree/{commit or 'v' + shapeservo_gym.__version__}/baselines/datasets.py"


def _requirements() -> list[str]:
    import importlib.metadata

    reqs = [f"shapeservo-gym=={shapeservo_gym.__version__}"]
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        reqs.append(f"pymunk=={importlib.metadata.version('pymunk')}")  # the physics: bit-for-bit replays
    return reqs


def describe(env_id: str, controller: str, seeds: Sequence[int], contours: bool, ref: dict[str, Any]) -> str:
    """The dataset's ``description``."""
    codes = ", ".join(f"{code}: {reason or 'none'}" for reason, code in FAILURE_CODES.items())
    keys = ", ".join(INFO_KEYS + (("contour",) if contours else ()))
    return (
        f"{controller} (baselines.controllers, shapeservo-gym {shapeservo_gym.__version__}) on {env_id} with "
        f"terminate_on_success=False (the evaluation protocol: 450-step episodes that end early only on a failure), "
        f"{len(seeds)} episodes from reset(seed={seeds[0]}..{seeds[-1]}). Failed episodes are included; "
        f"infos['failure'] codes {codes}, {OTHER_FAILURE}: other. infos keys: {keys}. Episode metadata: held, "
        f"reached, T_max, final_error, IAE, failure, failed. ref_min_score: the uniform random policy's mean return "
        f"on the same seeds; ref_max_score: the best mean return among {', '.join(ref['policies'])} "
        f"({ref['best']}). See baselines/datasets.py."
    )


def write_dataset(
    dataset_id: str,
    episodes: list[Episode],
    env_id: str,
    *,
    algorithm_name: str,
    ref_min_score: float,
    ref_max_score: float,
    description: str,
    extra_metadata: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> minari.MinariDataset:
    """Write ``episodes`` as the Minari dataset ``dataset_id`` (HDF5) under Minari's current root.

    The collection env and ``eval_env`` are ``gym.make(env_id, **EVAL_ENV_KWARGS)``'s spec.

    Raises:
        ValueError: the dataset exists and ``overwrite`` is False.
    """
    if overwrite and get_dataset_path(dataset_id).exists():
        minari.delete_dataset(dataset_id)
    namespace = dataset_id.partition("/")[0]
    if namespace not in list_local_namespaces():
        create_namespace(namespace, description="shapeservo-gym: demonstrations of the reference controllers")
    env = gym.make(env_id, **EVAL_ENV_KWARGS)
    try:
        buffers = [
            EpisodeBuffer(
                id=i, seed=e.buffer.seed, observations=e.buffer.observations, actions=e.buffer.actions,
                rewards=e.buffer.rewards, terminations=e.buffer.terminations, truncations=e.buffer.truncations,
                infos=e.buffer.infos,
            )
            for i, e in enumerate(episodes)
        ]
        dataset = minari.create_dataset_from_buffers(
            dataset_id=dataset_id,
            buffer=buffers,
            env=env,
            eval_env=env.spec,
            algorithm_name=algorithm_name,
            author=AUTHOR,
            author_email=CONTACT,
            code_permalink=_code_permalink(),
            ref_min_score=float(ref_min_score),
            ref_max_score=float(ref_max_score),
            num_episodes_average_score=len(episodes),
            description=description,
            data_format="hdf5",
            requirements=_requirements(),
        )
    finally:
        env.close()
    storage = dataset.storage
    rewards_stats = list(storage.apply(EpisodeMetadataCallback()))
    storage.update_episode_metadata([{**r, **e.metadata()} for r, e in zip(rewards_stats, episodes)])
    if extra_metadata:
        storage.update_metadata({"shapeservo": extra_metadata})
    return dataset


def _collect_job(job: tuple[str, str, tuple[int, ...], bool, int | None]) -> list[Episode]:
    env_id, name, seeds, contours, max_steps = job
    return collect(env_id, name, seeds, contours=contours, max_steps=max_steps)


def make_datasets(
    objects: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    n_episodes: int = 100,
    *,
    root: str | Path | None = None,
    contours: bool = False,
    max_steps: int | None = None,
    overwrite: bool = False,
    workers: int = 1,
    progress: Any = None,
    command: str | None = None,
) -> list[dict[str, Any]]:
    """Record and write the datasets of ``controllers`` (default all four) on ``objects`` (default all six).

    Args:
        objects: object names or env ids.
        controllers: names in :data:`baselines.controllers.CONTROLLERS`.
        n_episodes: episodes per dataset, on :func:`dataset_seeds` ``(n_episodes)``.
        root: Minari's root folder (None: ``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``).
        contours: keep the contours in ``infos``.
        max_steps: cut every episode after that many steps (quick checks; the description says so).
        overwrite: replace datasets that exist (else one that exists raises ``ValueError``).
        workers: processes that record the episodes (one job per object and policy).
        progress: a callable given one line per dataset written (e.g. ``print``), or None.
        command: the command line that made the datasets, kept in their metadata (``shapeservo`` key).

    Returns:
        One row per dataset: ``dataset_id``, ``episodes``, ``failed``, ``held_rate``, ``mean_return``,
        ``ref_min_score``, ``ref_max_score``, ``path``.

    Raises:
        TypeError, ValueError: an unknown object or controller, a count out of range.
    """
    from baselines.controllers import CONTROLLERS

    env_ids = [shapeservo_gym.resolve_env_id(o) for o in (objects or shapeservo_gym.OBJECT_NAMES)]
    names = list(controllers) if controllers is not None else list(CONTROLLERS)
    for name in names:
        if name not in CONTROLLERS:
            raise ValueError(f"controllers must be names in {list(CONTROLLERS)}, got {name!r}")
    if not names:
        raise ValueError("controllers must name at least one controller")
    seeds = tuple(dataset_seeds(n_episodes))
    workers = check_int(workers, "workers", low=1)
    contours = check_bool(contours, "contours")
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    with datasets_root(root) as where:
        existing = [dataset_id(e, n) for e in env_ids for n in names if get_dataset_path(dataset_id(e, n)).exists()]
    if existing and not overwrite:
        raise ValueError(f"dataset(s) {', '.join(existing)} exist under {where}; pass overwrite=True (--overwrite)")
    jobs = [(env_id, name, seeds, contours, max_steps) for env_id in env_ids for name in [*names, RANDOM]]
    if workers > 1:
        results = map_jobs(_collect_job, jobs, workers=workers, progress=False)
    else:
        results = [_collect_job(job) for job in jobs]
    episodes = {(job[0], job[1]): eps for job, eps in zip(jobs, results)}
    rows = []
    with datasets_root(root) as where:
        for env_id in env_ids:
            mean = {name: float(np.mean([e.ret for e in episodes[(env_id, name)]])) for name in [*names, RANDOM]}
            best = max(names, key=lambda n: mean[n])
            ref = {"policies": names, "best": best, "ref_min_score": mean[RANDOM], "ref_max_score": mean[best]}
            for name in names:
                eps = episodes[(env_id, name)]
                did = dataset_id(env_id, name)
                extra = {
                    "controller": name,
                    "env_id": env_id,
                    "env_kwargs": dict(EVAL_ENV_KWARGS),
                    "task_seeds": list(seeds),
                    "max_steps": max_steps,
                    "failure_codes": {str(k): v for k, v in FAILURE_CODES.items()} | {"other": OTHER_FAILURE},
                    "info_keys": list(INFO_KEYS) + (["contour"] if contours else []),
                    "reference": ref,
                    "command": command,
                }
                description = describe(env_id, name, seeds, contours, ref)
                if max_steps is not None:
                    description += f" Quick check: episodes cut at {max_steps} steps."
                write_dataset(
                    did, eps, env_id, algorithm_name=f"{name} (baselines.controllers)",
                    ref_min_score=ref["ref_min_score"], ref_max_score=ref["ref_max_score"],
                    description=description, extra_metadata=extra, overwrite=overwrite,
                )
                row = {
                    "dataset_id": did,
                    "episodes": len(eps),
                    "failed": sum(bool(e.summary["failure"]) for e in eps),
                    "held_rate": float(np.mean([bool(e.summary["held"]) for e in eps])),
                    "mean_return": mean[name],
                    "ref_min_score": ref["ref_min_score"],
                    "ref_max_score": ref["ref_max_score"],
                    "path": str(where / did),
                }
                rows.append(row)
                if progress is not None:
                    progress(
                        f"{did}: {row['episodes']} episodes ({row['failed']} failed, {row['held_rate']:.0%} held), "
                        f"mean return {row['mean_return']:.2f} (random {row['ref_min_score']:.2f}, best "
                        f"{best} {row['ref_max_score']:.2f}) -> {row['path']}"
                    )
    return rows

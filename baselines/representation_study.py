"""The representation study (issue #14, item 4): the reference controllers with each feature set on the same tasks.

For every object and reporting seed (:func:`baselines.evaluation.task_seeds`, 1000 and up) the **task** is drawn
once, by the evaluation's env (the paper's features, ``reset(seed=seed)``): its start and goal gripper poses
(:class:`Task`). Every feature set then runs that task through
``reset(seed=seed, options={"start_gripper_poses": ..., "goal_gripper_poses": ...})`` (the :class:`FixedTask`
wrapper), so the start and goal *shapes* are the same for every representation. Drawn with ``reset(seed=seed)``
alone they would not be: the goal sampler's feature-space thresholds (``min_feature_distance``,
``max_noise_floor``) are each set's own (:mod:`shapeservo_gym.feature_sets`), so a candidate start or goal that one
set accepts another rejects and the draws part. :func:`draw_task` records, per set, whether that happens; every
episode records how far its start and goal contours are from the task's (0 px when the property holds).

Each episode goes through the harness (:func:`baselines.evaluation.run_episode`, the controllers built by
:func:`baselines.suite.make_policy` with their defaults on the feature set's env: dimension and hold band from the
env), one job of a process pool, and is summarised by :meth:`~baselines.evaluation.EpisodeRecord.summary`. *Held*
and *reached* use each set's own success tolerance; the representation-independent yardsticks are the final
contour distance (px) to the goal contour and the mirror-end rate (:func:`shapeservo_gym.metrics.mirror_end`). The
noise floor of each set is measured on each task's start (:func:`shapeservo_gym.envs.observation.feature_noise_floor`
through the env's own image-path floor observer, 32 uniform sub-pixel shifts seeded by the task seed, as
``scripts/calibrate_feature_sets.py`` does), raw and in units of the set's tolerance.

Best representation per object: the set with the lowest median final contour distance over its episodes (and,
separately, the highest held rate), compared paired with every other set over the same tasks: per task the mean
over the controllers, then :func:`baselines.statistics.paired_difference` (bootstrap 95% CI). A verdict is stated
only where every interval excludes zero; otherwise the report says "no difference detected".

:func:`run_study` runs it and writes ``out/metrics.csv``, ``out/tasks.csv``, ``out/run.json``, the figures and
optionally the report (``docs/representations.md``): tables through :mod:`baselines.reporting` and
:mod:`baselines.suite`.
"""

from __future__ import annotations

import math
import os
import time
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines import reporting, statistics, suite
from baselines.controllers import CONTROLLERS
from baselines.controllers.base import HOLD_FRACTION, RELEASE_FRACTION
from baselines.evaluation import EVAL_ENV_KWARGS, TUNING_SEED_BASE, run_episode, task_seeds
from baselines.jobs import map_jobs
from baselines.markdown import generated_by, md_table, run_line, run_stamp
from shapeservo_gym import metrics, object_name
from shapeservo_gym.envs.observation import feature_noise_floor
from shapeservo_gym.feature_sets import FEATURE_SETS, make_feature_set
from shapeservo_gym.tasks import GOAL_DIFFICULTIES
from shapeservo_gym.validation import check_bool, check_choice, check_int

#: The feature sets of the default study, in report order (the first is the one tasks are drawn with).
DEFAULT_FEATURE_SETS = ("moments", "moments_reflection", "fourier", "points")
#: The feature set whose env draws the tasks: the evaluation's (``gym.make(id)``), so task ``seed`` is its task.
TASK_FEATURE_SET = "moments"
#: Reporting tasks per object: 6 objects x 4 sets x 4 controllers x 10 seeds = 960 episodes, 450 s and 645 s of wall
#: time in two runs on the project's shared 2-core VM (0.3-0.65 CPU s an episode; the finer sets cost more).
DEFAULT_N_SEEDS = 10
#: Sub-pixel shifts of the noise-floor measurement (uniform in [0, 1)^2 px, seeded by the task seed).
NOISE_SHIFTS = 32
#: The controller whose final contours the contour figure shows (the first controller run if it is not).
FIGURE_CONTROLLER = "FTSMC"
#: Colours of the feature sets in the figures (others: matplotlib's cycle).
FEATURE_COLORS = {
    "moments": "tab:blue", "moments_reflection": "tab:cyan", "fourier": "tab:orange", "points": "tab:green",
}  # fmt: skip


@dataclass(frozen=True)
class Task:
    """One task: the evaluation's start and goal of ``env_id`` at ``seed``, as gripper poses (SI) and contours (px)."""

    env_id: str
    seed: int
    start_poses: np.ndarray  #: (2, 3) gripper poses of the settled start
    goal_poses: np.ndarray  #: (2, 3) gripper poses of the settled goal
    start_contour: np.ndarray  #: (N, 2) px, as the env observed it at reset
    goal_contour: np.ndarray  #: (N, 2) px

    def options(self) -> dict[str, np.ndarray]:
        """The ``reset`` options that reproduce this task in an env of any feature set."""
        return {"start_gripper_poses": self.start_poses.copy(), "goal_gripper_poses": self.goal_poses.copy()}


class FixedTask(gym.Wrapper):
    """An env whose every ``reset`` drives to ``task``'s start and goal poses (:meth:`Task.options`).

    ``reset(seed=...)`` still seeds the env (the object's initial placement is drawn from it, so give the task's
    seed); options passed to ``reset`` override the task's.
    """

    def __init__(self, env: gym.Env, task: Task) -> None:
        super().__init__(env)
        if not isinstance(task, Task):
            raise TypeError(f"task must be a Task, got {type(task).__name__}")
        self.task = task

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """``env.reset(seed=seed, options=task options | options)``."""
        return self.env.reset(seed=seed, options={**self.task.options(), **(options or {})})


def feature_label(name: str, params: Mapping[str, Any] | None = None) -> str:
    """``"fourier"``, or ``"fourier(harmonics=4)"`` with parameters (as ``scripts/calibrate_feature_sets.py``)."""
    return name + ("" if not params else "(" + ", ".join(f"{k}={v}" for k, v in params.items()) + ")")


def _env(env_id: str, features: str, params: Mapping[str, Any] | None, difficulty: str) -> gym.Env:
    return gym.make(
        env_id, **EVAL_ENV_KWARGS, goal_difficulty=difficulty, features=features,
        feature_params=dict(params) if params else None,
    )  # fmt: skip


def draw_task(
    env_id: str,
    seed: int,
    feature_sets: Sequence[str] = DEFAULT_FEATURE_SETS,
    feature_params: Mapping[str, Mapping[str, Any]] | None = None,
    difficulty: str = "default",
) -> dict[str, Any]:
    """The task of ``env_id`` at ``seed`` and, per feature set, its noise floor at the start and its seed-only draw.

    Returns ``{"task": Task, "replay_start_px", "replay_goal_px", "sets": {name: {...}}}``: the largest distance (px)
    between the exact outline of the drawn start (goal) and that of its replay through :meth:`Task.options` in the
    same env (NaN for the goal where the env's goal keeps no outline), and per set: ``label``, ``tolerance`` (the set's
    success tolerance), ``noise_floor`` (raw) and ``noise_floor_tol`` (over the tolerance) of the resting start,
    and ``seed_only_start_px`` / ``seed_only_goal_px``: the largest distance (px) between the task's start (goal)
    contour and the one ``reset(seed=seed)`` of that set's env draws by itself (0.0 for the set that drew it).
    """
    params = dict(feature_params or {})
    env = _env(env_id, TASK_FEATURE_SET, None, difficulty)
    try:
        _, info = env.reset(seed=seed)
        base = env.unwrapped
        task = Task(
            env_id, int(seed), np.array(info["gripper_poses"], dtype=np.float64),
            np.array(base.goal.gripper_poses, dtype=np.float64), np.array(info["contour"]),
            np.array(info["goal_contour"]),
        )  # fmt: skip
        outline = base.scene.outline()
        goal_outline = getattr(base.goal, "outline", None)
        env.reset(seed=seed, options=task.options())
        px = base.observer.camera.px_per_m
        replay_start = float(np.max(np.abs(base.scene.outline() - outline))) * px
        replay_goal = (
            math.nan if goal_outline is None else float(np.max(np.abs(base.goal.outline - goal_outline))) * px
        )
    finally:
        env.close()
    shifts = np.random.default_rng(seed).uniform(0.0, 1.0, (NOISE_SHIFTS, 2))
    sets: dict[str, dict[str, Any]] = {}
    for name in feature_sets:
        fs_env = _env(env_id, name, params.get(name), difficulty)
        try:
            fs_base = fs_env.unwrapped
            floor = feature_noise_floor(fs_base.task.floor_observer, outline, shifts)
            tol = float(fs_base.success_tolerance)
            if name == TASK_FEATURE_SET and not params.get(name):
                start_px = goal_px = 0.0
            else:
                _, own = fs_env.reset(seed=seed)
                start_px = float(np.max(np.abs(own["contour"] - task.start_contour)))
                goal_px = float(np.max(np.abs(own["goal_contour"] - task.goal_contour)))
        finally:
            fs_env.close()
        sets[name] = {
            "label": feature_label(name, params.get(name)),
            "tolerance": tol,
            "noise_floor": floor,
            "noise_floor_tol": floor / tol,
            "seed_only_start_px": start_px,
            "seed_only_goal_px": goal_px,
        }
    return {"task": task, "replay_start_px": replay_start, "replay_goal_px": replay_goal, "sets": sets}


def _task_job(job: tuple) -> dict[str, Any]:
    env_id, seed, feature_sets, feature_params, difficulty = job
    return draw_task(env_id, seed, feature_sets, feature_params, difficulty)


def _episode_job(job: tuple) -> dict[str, Any]:
    task, name, params, label, controller, difficulty, max_steps, keep_curves = job
    t0, c0 = time.perf_counter(), time.process_time()
    env = FixedTask(_env(task.env_id, name, params, difficulty), task)
    try:
        policy = suite.make_policy(controller, env)
        record = run_episode(env, policy, task.seed, policy_name=controller, max_steps=max_steps)
    finally:
        env.close()
    row = record.summary()
    row.update(
        condition=label,
        difficulty=difficulty,
        features=label,
        feature_set=name,
        controller=controller,
        object=object_name(task.env_id),
        start_diff_px=float(np.max(np.abs(record.contours[0] - task.start_contour))),
        goal_diff_px=float(np.max(np.abs(record.goal_contour - task.goal_contour))),
        wall_s=time.perf_counter() - t0,
        cpu_s=time.process_time() - c0,
    )
    return {"row": row, "curves": record.curves() if keep_curves else None}


#: Relative cost of an episode per feature set, to queue the expensive jobs first (the 64-D and 33-D sets).
_COST = {"points": 2.0, "fourier": 1.6}


def _pool_map(fn, jobs: list, workers: int, progress: bool, desc: str) -> list:
    return map_jobs(fn, jobs, workers=workers, progress=progress, desc=desc)


def _check_feature_params(feature_params: Any, feature_sets: list[str]) -> dict[str, dict[str, Any]]:
    """``feature_params`` as a dict of set -> dict, each set among ``feature_sets`` and its parameters valid."""
    if feature_params is None:
        return {}
    if not isinstance(feature_params, Mapping):
        raise TypeError(f"feature_params must be a dict of feature set -> dict, got {type(feature_params).__name__}")
    out = {}
    for name, params in feature_params.items():
        if name not in feature_sets:
            raise ValueError(f"feature_params names {name!r}, which is not among feature_sets {feature_sets}")
        if not isinstance(params, Mapping):
            raise TypeError(f"feature_params[{name!r}] must be a dict, got {type(params).__name__}")
        make_feature_set(name, dict(params))  # raises naming a bad parameter
        out[name] = dict(params)
    return out


def _check_args(objects, controllers, feature_sets, feature_params, n_seeds, workers, max_steps, difficulty, progress):
    """Validate :func:`run_study`'s arguments (messages name them); return them normalised."""
    objects = list(shapeservo_gym.ENV_IDS) if objects is None else list(objects)
    controllers = list(CONTROLLERS) if controllers is None else list(controllers)
    feature_sets = list(DEFAULT_FEATURE_SETS) if feature_sets is None else list(feature_sets)
    for names, what in ((objects, "objects"), (controllers, "controllers"), (feature_sets, "feature_sets")):
        if not names:
            raise ValueError(f"{what} must name at least one, got none")
        if len(set(names)) != len(names):
            raise ValueError(f"{what} names one twice: {names}")
    try:
        objects = [shapeservo_gym.resolve_env_id(o) for o in objects]
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"objects: {exc}") from None
    for name in controllers:
        check_choice(name, "controllers", CONTROLLERS)
    for name in feature_sets:
        check_choice(name, "feature_sets", FEATURE_SETS)
    feature_params = _check_feature_params(feature_params, feature_sets)
    labels = [feature_label(n, feature_params.get(n)) for n in feature_sets]
    n_seeds = check_int(n_seeds, "n_seeds", low=1, high=TUNING_SEED_BASE - 1000)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    difficulty = check_choice(difficulty, "difficulty", tuple(GOAL_DIFFICULTIES))
    progress = check_bool(progress, "progress")
    return objects, controllers, feature_sets, feature_params, labels, n_seeds, workers, max_steps, difficulty, progress


def run_study(
    out: Path,
    objects: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    feature_sets: Sequence[str] | None = None,
    n_seeds: int = DEFAULT_N_SEEDS,
    *,
    feature_params: Mapping[str, Mapping[str, Any]] | None = None,
    workers: int | None = None,
    max_steps: int | None = None,
    difficulty: str = "default",
    report: Path | None = None,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Run the study and write ``out/``; return ``{"rows", "tasks", "curves", "wall_s", "labels"}``.

    Args:
        out: Folder of ``metrics.csv`` (one row per episode), ``tasks.csv`` (one row per task and feature set),
            ``run.json`` and the figures.
        objects: Object names or env ids (default all six).
        controllers: Names in :data:`baselines.controllers.CONTROLLERS` (default all four), with their defaults.
        feature_sets: Names in :data:`shapeservo_gym.feature_sets.FEATURE_SETS` (default
            :data:`DEFAULT_FEATURE_SETS`).
        n_seeds: Reporting tasks per object, seeds ``1000 ..`` (an int in [1, 1000]).
        feature_params: Feature set -> its parameters (a set left out: its defaults).
        workers: Processes (None or 0: one per core).
        max_steps: Cut episodes after that many steps (smoke runs: held, IAE then mean little); None: 15 s.
        difficulty: The goal difficulty the tasks are drawn with (``"default"`` or ``"hard"``).
        report: Also write the Markdown report there (``docs/representations.md``).
        progress: Show progress bars.
        command: The command line recorded in ``run.json`` and the report.

    ``curves`` maps ``(object, feature label, controller)`` to :meth:`EpisodeRecord.curves` of the first seed.

    Raises:
        TypeError: an argument of the wrong type (a name that is not a str, a bool or a float for a count).
        ValueError: an unknown or repeated name, an empty list, a count out of range, a bad feature parameter.
    """
    (objects, controllers, feature_sets, feature_params, labels, n_seeds, workers, max_steps, difficulty,
     progress) = _check_args(objects, controllers, feature_sets, feature_params, n_seeds, workers, max_steps,
                             difficulty, progress)  # fmt: skip
    seeds = task_seeds(n_seeds)
    workers = workers or os.cpu_count() or 1
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    drawn = _pool_map(
        _task_job, [(e, s, feature_sets, feature_params, difficulty) for e in objects for s in seeds],
        workers, progress, "tasks",
    )  # fmt: skip
    task_wall = time.perf_counter() - t0
    jobs = [
        (d["task"], name, feature_params.get(name), label, ctrl, difficulty, max_steps, d["task"].seed == seeds[0])
        for d in drawn
        for name, label in zip(feature_sets, labels)
        for ctrl in controllers
    ]
    jobs.sort(key=lambda j: -_COST.get(j[1], 1.0))  # stable: the costly sets first, then the given order
    results = _pool_map(_episode_job, jobs, workers, progress, "episodes")
    wall = time.perf_counter() - t0
    rank = {x: i for i, x in enumerate(objects + labels + controllers)}
    results.sort(key=lambda r: (rank[r["row"]["env_id"]], rank[r["row"]["features"]], rank[r["row"]["policy"]],
                                r["row"]["seed"]))  # fmt: skip
    rows = [r["row"] for r in results]
    task_rows = [
        {"env_id": d["task"].env_id, "object": object_name(d["task"].env_id), "seed": d["task"].seed,
         "feature_set": name, "features": s["label"], "replay_start_px": d["replay_start_px"],
         "replay_goal_px": d["replay_goal_px"], **{k: v for k, v in s.items() if k != "label"}}
        for d in drawn
        for name, s in d["sets"].items()
    ]  # fmt: skip
    curves = {
        (r["row"]["object"], r["row"]["features"], r["row"]["policy"]): r["curves"]
        for r in results
        if r["curves"] is not None
    }
    reporting.write_csv(rows, out / "metrics.csv")
    reporting.write_csv(task_rows, out / "tasks.csv")
    names = [object_name(e) for e in objects]
    figure_controller = FIGURE_CONTROLLER if FIGURE_CONTROLLER in controllers else controllers[0]
    title = f"{', '.join(controllers)} pooled, {difficulty} goals, seeds {suite.seed_range(seeds)}"
    plot_held(rows, names, labels, out / "held.png", title=title)
    plot_final_contours(curves, names, labels, figure_controller, out / "final_contours.png")
    meta = {
        "wall_s": wall,
        "task_wall_s": task_wall,
        "workers": workers,
        **run_stamp(n_seeds, seeds, TUNING_SEED_BASE),
        "episodes": len(rows),
        "tasks": len(drawn),
        "objects": objects,
        "controllers": controllers,
        "feature_sets": feature_sets,
        "feature_params": feature_params,
        "labels": labels,
        "difficulty": difficulty,
        "max_steps": max_steps,
        "figure_controller": figure_controller,
        "command": command,
        "timing": suite.timing(rows),
    }
    reporting.write_run_json(meta, out)
    if report is not None:
        write_report(Path(report), out, rows, task_rows, meta)
    return {"rows": rows, "tasks": task_rows, "curves": curves, "wall_s": wall, "labels": labels}


# ---------------------------------------------------------------------- figures
def _feature_colors(labels: Sequence[str]):
    """The feature sets' colours in :data:`baselines.reporting.POLICY_COLORS` for the duration of a plot."""
    added = {
        label: FEATURE_COLORS[label.split("(")[0]]
        for label in labels
        if label.split("(")[0] in FEATURE_COLORS and label not in reporting.POLICY_COLORS
    }
    return reporting.temporary_colors(added)


def by_feature_set(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows with ``policy`` set to the feature label: the reporting helpers then group by feature set."""
    return [{**r, "policy": r["features"]} for r in rows]


def by_controller_and_set(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows with ``policy`` set to ``"FTSMC [fourier]"``: one group per controller and feature set."""
    return [{**r, "policy": f"{r['controller']} [{r['features']}]"} for r in rows]


def plot_held(rows: list[dict[str, Any]], names: list[str], labels: list[str], path: Path, title: str = "") -> None:
    """Held rate and final contour distance per object and feature set (:func:`reporting.plot_held_and_distance`)."""
    with _feature_colors(labels):
        reporting.plot_held_and_distance(by_feature_set(rows), names, labels, path, title)


def plot_final_contours(curves: dict, names: list[str], labels: list[str], controller: str, path: Path) -> None:
    """One task per object (the first seed): ``controller``'s final contour with each feature set (columns)."""
    episodes = {
        n: {lab: curves[(n, lab, controller)] for lab in labels if (n, lab, controller) in curves} for n in names
    }
    reporting.plot_final_contours(episodes, path, f"{controller}, per feature set", mirror=True)


# ---------------------------------------------------------------------- statistics
def per_task_means(rows: list[dict[str, Any]], metric: str) -> dict[str, dict[tuple[str, int], float]]:
    """Feature label -> (env_id, seed) -> the mean of ``metric`` over the controllers on that task (NaN: none)."""
    acc: dict[str, dict[tuple[str, int], list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        v = r.get(metric)
        acc[r["features"]][(r["env_id"], r["seed"])].append(math.nan if v is None or v == "" else float(v))
    return {lab: {t: (float(np.mean(v)) if np.all(np.isfinite(v)) else math.nan) for t, v in g.items()}
            for lab, g in acc.items()}  # fmt: skip


def compare_sets(rows: list[dict[str, Any]], a: str, b: str, metric: str, seed: int = 0) -> statistics.PairedDifference:
    """Paired ``a - b`` of ``metric`` over the tasks both feature sets ran (per task: mean over the controllers)."""
    means = per_task_means(rows, metric)
    common = sorted(set(means.get(a, {})) & set(means.get(b, {})))
    return statistics.paired_difference([means[a][t] for t in common], [means[b][t] for t in common], seed=seed)


def _median(rows: list[dict[str, Any]], metric: str) -> float:
    return reporting.column_stats([r.get(metric) for r in rows]).median


def _rate(rows: list[dict[str, Any]], metric: str) -> float:
    return reporting.column_stats([r.get(metric) for r in rows]).mean


def best_feature_sets(rows: list[dict[str, Any]], labels: list[str]) -> dict[str, Any]:
    """The best set of ``rows`` (one object, or all) by each yardstick, and its paired comparisons.

    ``distance``: the lowest median final contour distance (ties: the higher held rate); ``held``: the highest
    held rate (ties: the lower median distance). Each: ``{"best": label, "value": ..., "diffs": {other:
    PairedDifference other - best (distance) or best - other (held)}, "verdict": label or None}``; the verdict is
    the best set only when every interval lies on its side of zero.
    """
    present = [lab for lab in labels if any(r["features"] == lab for r in rows)]
    groups = {lab: [r for r in rows if r["features"] == lab] for lab in present}

    def finite(x: float, fill: float) -> float:
        return x if np.isfinite(x) else fill

    out: dict[str, Any] = {}
    dist_key = {lab: (finite(_median(g, "final_contour_distance"), math.inf), -finite(_rate(g, "held"), 0.0))
                for lab, g in groups.items()}  # fmt: skip
    held_key = {lab: (-finite(_rate(g, "held"), 0.0), finite(_median(g, "final_contour_distance"), math.inf))
                for lab, g in groups.items()}  # fmt: skip
    for what, key, metric in (("distance", dist_key, "final_contour_distance"), ("held", held_key, "held")):
        if not present:
            out[what] = {"best": None, "value": math.nan, "diffs": {}, "verdict": None}
            continue
        best = min(present, key=lambda lab: key[lab])
        if what == "distance":
            diffs = {o: compare_sets(rows, o, best, metric) for o in present if o != best}
        else:
            diffs = {o: compare_sets(rows, best, o, metric) for o in present if o != best}
        resolved = bool(diffs) and all(d.above for d in diffs.values())
        value = _median(groups[best], metric) if what == "distance" else _rate(groups[best], metric)
        out[what] = {"best": best, "value": value, "diffs": diffs, "verdict": best if resolved else None}
    return out


# ---------------------------------------------------------------------- the report
def _verdict(entry: dict[str, Any]) -> str:
    """The verdict cell: the best set in bold, or "no difference detected" against the sets not resolved.

    ``entry["diffs"]`` are oriented so that an interval above 0 favours the best set.
    """
    if entry["verdict"]:
        return f"**{entry['verdict']}**"
    diffs = entry["diffs"]
    if not diffs:
        return "—"
    open_ = [o for o, d in diffs.items() if d.contains_zero]
    better = [o for o, d in diffs.items() if d.above]
    worse = [o for o, d in diffs.items() if d.below]
    text = "no difference detected" + (f" against {', '.join(open_)}" if open_ else "")
    if better:
        text += f"; better than {', '.join(better)}"
    if worse:
        text += f"; worse than {', '.join(worse)}"
    return text


def summary_table(rows, task_rows, names: list[str], labels: list[str]) -> str:
    """Per object (and all) and feature set: the headline columns."""
    header = [
        "object", "feature set", "tolerance", "held", "reached", "contour dist. median (px)", "contour dist. p90 (px)",
        "mirror end", "IAE", "IAE / tol.", "noise floor at start, median (max)", "floor / tol., median",
    ]  # fmt: skip
    table = []
    for name in names + ["all"]:
        for lab in labels:
            g = [r for r in rows if r["features"] == lab and (name == "all" or r["object"] == name)]
            t = [r for r in task_rows if r["features"] == lab and (name == "all" or r["object"] == name)]
            if not g:
                continue
            tols = sorted({float(r["tolerance"]) for r in g})
            floor = reporting.column_stats([r["noise_floor"] for r in t])
            floor_max = max((float(r["noise_floor"]) for r in t), default=math.nan)
            cells = [
                ", ".join(f"{x:.4g}" for x in tols),
                reporting.rate_cell(g, "held"),
                reporting.rate_cell(g, "reached"),
                f"{_median(g, 'final_contour_distance'):.1f}",
                f"{reporting.column_stats([r.get('final_contour_distance') for r in g]).p90:.1f}",
                reporting.rate_cell(g, "mirror_end"),
                reporting.format_cell(reporting.column_stats([r.get("IAE") for r in g]), "{:.3f}", "mean", len(g)),
                reporting.format_cell(
                    reporting.column_stats([r["IAE"] / r["tolerance"] for r in g]), "{:.1f}", "mean", len(g)
                ),
                f"{floor.median:.4f} ({floor_max:.4f})",
                f"{reporting.column_stats([r['noise_floor_tol'] for r in t]).median:.2f}",
            ]
            table.append([name, lab, *cells])
    return md_table(header, table)


def distance_overview(rows, names: list[str], labels: list[str]) -> str:
    """Median (p90) final contour distance, px, per feature set (rows) and object (columns)."""
    table = []
    for lab in labels:
        cells = []
        for name in names + ["all"]:
            s = reporting.column_stats(
                [r.get("final_contour_distance") for r in rows
                 if r["features"] == lab and (name == "all" or r["object"] == name)]
            )  # fmt: skip
            cells.append("—" if s.count == 0 else f"{s.median:.1f} ({s.p90:.1f})")
        table.append([lab, *cells])
    return md_table(["feature set", *names, "all"], table)


def best_table(rows, names: list[str], labels: list[str]) -> tuple[str, dict[str, dict[str, Any]]]:
    """Per object (and all): the best set by each yardstick, every paired comparison, the verdict."""
    table = []
    found = {}
    for name in names + ["all"]:
        sel = [r for r in rows if name == "all" or r["object"] == name]
        b = best_feature_sets(sel, labels)
        found[name] = b
        cells = []
        for what, fmt in (("distance", "{:+.2f}"), ("held", "{:+.0%}")):
            e = b[what]
            if e["best"] is None:
                cells += ["—", "—", "—"]
                continue
            value = f"{e['value']:.1f} px" if what == "distance" else f"{e['value']:.0%}"
            cells.append(f"{e['best']} ({value})")
            cells.append("; ".join(f"{o}: {d.text(fmt)}" for o, d in e["diffs"].items()) or "—")
            cells.append(_verdict(e))
        table.append([name, *cells])
    header = ["object", "lowest median contour dist.", "others - it, mean [95% CI] (tasks)", "verdict",
              "highest held rate", "it - others, mean [95% CI] (tasks)", "verdict"]  # fmt: skip
    return md_table(header, table), found


def pairwise_table(rows, labels: list[str]) -> str:
    """Every pair of feature sets, all objects pooled: paired differences over the tasks."""
    metrics_ = (("held", "{:+.0%}"), ("final_contour_distance", "{:+.2f}"), ("mirror_end", "{:+.0%}"))
    table = [
        [f"{a} - {b}", *(compare_sets(rows, a, b, m).text(fmt) for m, fmt in metrics_)]
        for i, a in enumerate(labels)
        for b in labels[i + 1:]
    ]
    return md_table(["A - B", "held rate", "final contour dist. (px)", "mirror-end rate"], table)


def same_task_lines(rows, task_rows, labels: list[str], meta: dict[str, Any]) -> list[str]:
    """The same-task check: the episodes' distance to the task, and what seed-only draws would have done."""
    start = max((float(r["start_diff_px"]) for r in rows), default=math.nan)
    goal = max((float(r["goal_diff_px"]) for r in rows), default=math.nan)
    n_tasks = meta["tasks"]
    lines = [
        f"**Same tasks.** Each task is the evaluation's: `gym.make(id)` (the paper's features, "
        f"`{meta['difficulty']}` goals) reset with the seed draws its start and goal; every feature set then runs "
        "it through `reset(seed=seed, options={\"start_gripper_poses\": ..., \"goal_gripper_poses\": ...})` "
        "(`baselines.representation_study.FixedTask`). Over the "
        f"{len(rows)} episodes, the largest distance between an episode's start (goal) contour and its task's is "
        f"{start:.3g} px ({goal:.3g} px). {_replay_sentence(task_rows)}",
        "",
        "Drawn with `reset(seed=seed)` alone, each set's goal sampler (its own `min_feature_distance` and "
        f"`max_noise_floor`) would have drawn another start or goal on these of the {n_tasks} tasks (a contour "
        "more than 0.5 px from the task's; the largest such distance):",
        "",
    ]
    table = []
    for lab in labels:
        t = [r for r in task_rows if r["features"] == lab]
        s = sum(float(r["seed_only_start_px"]) > 0.5 for r in t)
        g = sum(float(r["seed_only_goal_px"]) > 0.5 for r in t)
        big = max((max(float(r["seed_only_start_px"]), float(r["seed_only_goal_px"])) for r in t), default=0.0)
        table.append([lab, f"{s} / {len(t)}", f"{g} / {len(t)}", f"{big:.0f}"])
    header = ["feature set", "tasks with another start", "tasks with another goal", "largest distance (px)"]
    return [*lines, md_table(header, table), ""]


def _replay_sentence(task_rows: list[dict[str, Any]]) -> str:
    """How closely the pose replay reproduces the drawn tasks' exact outlines (largest per object where not 0)."""
    per: dict[str, float] = {}
    goal_known = True
    for r in task_rows:
        g = float(r["replay_goal_px"])
        goal_known = goal_known and np.isfinite(g)
        per[r["object"]] = max(per.get(r["object"], 0.0), float(r["replay_start_px"]), g if np.isfinite(g) else 0.0)
    what = "start and goal outlines" if goal_known else "start outlines (the goals keep no outline)"
    return (
        f"Replayed through its poses in the paper's env, each drawn task's exact {what} are reproduced to within "
        f"{max(per.values(), default=math.nan):.2g} px (largest per object: "
        + ", ".join(f"{o} {v:.2g}" for o, v in per.items())
        + ")."
    )


def write_report(path: Path, out: Path, rows, task_rows, meta: dict[str, Any]) -> None:
    """``docs/representations.md``: protocol and same-task check, headline tables, best set per object, details."""
    rel = os.path.relpath(out, path.parent)
    names = [object_name(e) for e in meta["objects"]]
    labels, controllers, seeds = meta["labels"], meta["controllers"], meta["seeds"]
    command = meta.get("command") or f"python scripts/representation_study.py --out {out} --report {path}"
    tol = {lab: sorted({float(r["tolerance"]) for r in rows if r["features"] == lab}) for lab in labels}
    parts = [
        "# Representation study: the reference controllers with each feature set on the same tasks",
        "",
        generated_by(command, meta, f" ({meta['tasks']} tasks x {len(labels)} feature sets x {len(controllers)} "
                     "controllers)"),
        "",
        f"**Seeds.** The reporting seeds {suite.seed_range(seeds)} ({len(seeds)} task"
        f"{'s' if len(seeds) > 1 else ''} per object, `baselines.evaluation.task_seeds`); nothing here was tuned "
        f"(the controllers' defaults were chosen on the tuning seeds {meta['tuning_seed_base']}+ with the paper's "
        "features and are not retuned per set).",
        "",
        *same_task_lines(rows, task_rows, labels, meta),
        f"**Protocol.** Controllers {', '.join(controllers)} with their defaults (`CONTROLLERS[name].from_env(env)`: "
        f"the feature dimension and the hold band, {HOLD_FRACTION:g} / {RELEASE_FRACTION:g} x the tolerance, come from "
        "the env); episodes run the "
        "full horizon (`terminate_on_success=False`). *Held* and *reached* use each set's own success tolerance "
        "(`docs/feature_sets.md`): "
        + ", ".join(f"{lab} {', '.join(f'{x:.4g}' for x in tol[lab])}" for lab in labels)
        + ". They are not comparable across sets; the yardsticks that are: the final contour distance (px, mean "
        "symmetric nearest-point distance of the last contour to the goal contour) and the *mirror end* (the final "
        f"contour within {metrics.MIRROR_RATIO:g} x its goal distance of the goal's mirror image, at least "
        f"{metrics.MIRROR_MIN_PX:g} px from the goal: `shapeservo_gym.metrics.mirror_end`). IAE is in each set's "
        "units, also given over its tolerance. The noise floor is that of each task's resting start "
        f"(`feature_noise_floor` on the env's image-path observer, {NOISE_SHIFTS} uniform sub-pixel shifts seeded by "
        "the task seed), raw and over the tolerance.",
        "",
    ]
    if meta.get("max_steps"):
        parts += [f"**Episodes cut at {meta['max_steps']} steps** (a smoke run): held and IAE mean little.", ""]
    pooled = {lab: [r for r in rows if r["features"] == lab] for lab in labels}
    parts += [
        "## Headline",
        "",
        "Over all objects and controllers: "
        + "; ".join(
            f"{lab} holds {_rate(g, 'held'):.0%}, median final contour distance "
            f"{_median(g, 'final_contour_distance'):.1f} px, mirror ends {_rate(g, 'mirror_end'):.0%}"
            for lab, g in pooled.items()
            if g
        )
        + ".",
        "",
        "Held rate (count), the controllers pooled:",
        "",
        suite.held_overview(by_feature_set(rows), names, labels, "feature set"),
        "",
        "Final contour distance, median (p90), px, the controllers pooled:",
        "",
        distance_overview(rows, names, labels),
        "",
        f"![held rate and final contour distance per object and feature set]({rel}/held.png)",
        "",
        "## Which representation servos each object best",
        "",
        "Per object, the set with the lowest median final contour distance over its episodes (ties: the higher held "
        "rate) and the set with the highest held rate (ties: the lower median distance), each compared with every "
        "other set paired over the same tasks: per task the mean over the controllers, then the mean difference and "
        f"its bootstrap 95% CI (`baselines.statistics.paired_difference`, {statistics.DEFAULT_N_BOOT:,} resamples, "
        "seed 0). The verdict names the set only where every interval excludes zero on its side; otherwise it says "
        "\"no difference detected\" against the sets whose interval contains zero, and which comparisons did resolve. "
        "Held rates are each set's own tolerance's.",
        "",
    ]
    table, found = best_table(rows, names, labels)
    parts += [table, ""]
    verdicts = [(n, found[n]["distance"]["verdict"]) for n in names]
    named = [f"{n}: {v}" for n, v in verdicts if v]
    parts += [
        "By the final contour distance a set is resolved as best on "
        f"{len(named)} of {len(names)} objects" + (f" ({'; '.join(named)})" if named else "") + "; by the held rate on "
        f"{sum(1 for n in names if found[n]['held']['verdict'])} of {len(names)}.",
        "",
        "## Feature sets against each other, all objects pooled",
        "",
        "Paired over the same tasks (object, seed), per task the mean over the controllers; mean [95% CI] (tasks).",
        "",
        pairwise_table(rows, labels),
        "",
        "## Per object and feature set",
        "",
        "The controllers pooled. Rates with counts; IAE mean ± std over the episodes.",
        "",
        summary_table(rows, task_rows, names, labels),
        "",
        "## Per controller and feature set",
        "",
        "Held rate (count), each set's own tolerance:",
        "",
        suite.held_overview(by_controller_and_set(rows), names,
                            [f"{c} [{lab}]" for c in controllers for lab in labels], "controller [feature set]"),
        "",
        f"Final contours of {meta['figure_controller']} on each object's first task (seed {seeds[0]}), one column "
        "per feature set:",
        "",
        f"![final contours per feature set]({rel}/final_contours.png)",
        "",
        "## Per object (every column of the evaluation's tables)",
        "",
    ]
    stats = reporting.aggregate(by_controller_and_set(rows))
    policies = [f"{c} [{lab}]" for lab in labels for c in controllers]
    for env_id, name in zip(meta["objects"], names):
        parts += [f"### {name}", "", reporting.markdown_table(env_id, stats, policies), ""]
    parts += [
        "## Time",
        "",
        f"{run_line(meta)} (the {meta['tasks']} task draws and noise floors: {meta['task_wall_s']:.0f} s of it). "
        "Per episode (one worker; reset, episode and metrics), the condition being the feature set:",
        "",
        suite.timing_table(meta),
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts))

"""The robustness study (issue #17, item 2): the reference controllers under each perturbation family and level.

For every object, reporting seed (:func:`baselines.evaluation.task_seeds`, 1000 and up) and controller of
:data:`baselines.controllers.CONTROLLERS` (built with ``from_env(env)``, their defaults), one episode runs at the
**nominal** level 0 (``perturbations=None``: the evaluation's env, bit for bit) and one at each level 1..3 of each
family of :mod:`shapeservo_gym.perturbations` (``PerturbationConfig.level(family, level)``): ``unknown_object``,
``time_varying``, ``camera``, ``actuation``. The nominal episode is shared by the families (it is level 0 of each).
Every episode runs the full horizon (:data:`baselines.evaluation.EVAL_ENV_KWARGS`, ``terminate_on_success=False``)
through :func:`baselines.evaluation.run_episode` (one job of a process pool per task and level: every controller on
one env, whose task cache restores the task for each after the first, bit for bit), and is summarised by
:meth:`~baselines.evaluation.EpisodeRecord.summary`; the values each family drew at reset
(``info["perturbation"]``) are kept in the row as ``p_<family>_<name>`` (an array as its largest absolute entry).

A task is (object, seed). With only the time-varying, camera or actuation family on, the start and goal gripper
poses are those of the nominal task of the same seed (the family draws after the goal); the unknown object is drawn
before the start and goal, so its tasks share the seed, not the shapes. :func:`same_task_check` measures both.

Per (object, controller, family, level), :func:`cell_stats`: the held rate (count), the final contour distance
(median, p90; px), the IAE (median; ``sum ||e1|| dt``, units of the features x s) and the failures (episodes whose
``failure`` is set). Pooled over objects, the same on all tasks of a controller.

Verdicts (:func:`claim_verdicts`), from paired bootstrap 95% CIs over the tasks (:mod:`baselines.statistics`,
10,000 resamples, seed 0), pooled over the objects, at :data:`VERDICT_LEVEL`:

* *model-free* (the paper: the controllers need no model and suit objects with anisotropic and time-varying
  physical properties), per controller and family in :data:`MODEL_FREE_FAMILIES`: the drop
  ``d_i = held_i(level 2) - held_i(nominal)`` per task; supported if the CI of its mean lies above
  ``-DROP_MARGIN`` (10 points), refuted if it lies entirely below, otherwise cannot separate. A controller's
  word is the worse over the families (refuted > cannot separate > supported).
* *SMC robust* (sliding-mode control is robust to model and parameter uncertainty), per family in
  :data:`SMC_FAMILIES`: per task the mean drop of :data:`SMC` minus the mean drop of :data:`NON_SMC`; supported if
  the CI lies above 0 (SMC loses less), refuted if below 0, otherwise cannot separate; the claim's word is the
  worse over the families.

:func:`run_study` runs it and writes ``out/metrics.csv`` (one row per episode), ``out/cells.csv`` (the table),
``out/verdicts.json``, ``out/run.json``, the figures and optionally the report (``docs/robustness.md``).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import shapeservo_gym
from baselines import reporting, statistics, suite
from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS, REPORTING_SEED_BASE, TUNING_SEED_BASE, run_episode, task_seeds
from baselines.markdown import generated_by, md_table, rate_cell, run_line, run_stamp
from shapeservo_gym import object_name
from shapeservo_gym.perturbations import FAMILIES, LEVELS, PerturbationConfig
from shapeservo_gym.validation import check_bool, check_choice, check_int

__all__ = [
    "DEFAULT_LEVELS",
    "DEFAULT_N_SEEDS",
    "DROP_MARGIN",
    "MODEL_FREE_FAMILIES",
    "NOMINAL",
    "NON_SMC",
    "SMC",
    "SMC_FAMILIES",
    "VERDICT_LEVEL",
    "Verdict",
    "cell_stats",
    "cells_table",
    "claim_verdicts",
    "held_drop",
    "perturbation_config",
    "run_study",
    "smc_drop_difference",
]

#: Levels of the default study: 0 (nominal, ``perturbations=None``) and the three named levels of each family.
DEFAULT_LEVELS = (0, 1, 2, 3)
#: Reporting tasks per object (seeds 1000-1009): 6 objects x 4 controllers x 13 conditions x 10 = 3,120 episodes.
#: Sized on the project's shared 2-core VM: a 1-seed run (312 episodes) took 186 s with 2 workers (0.6 s of wall
#: time an episode, 0.3 CPU s, load average about 5), so about 31 minutes at 10 seeds; the 10-seed run of
#: docs/robustness.md took 3,098 s (0.34-0.38 CPU s an episode) with the host's load average at 10-12.
DEFAULT_N_SEEDS = 10
#: The ``family`` of the level-0 rows (shared by every family).
NOMINAL = "nominal"
#: The level the verdicts are decided at.
VERDICT_LEVEL = 2
#: Model-free verdict: a drop of the held rate smaller than this (a fraction: 10 points) is "no real loss".
DROP_MARGIN = 0.10
#: Families of the model-free claim (anisotropic and time-varying physical properties).
MODEL_FREE_FAMILIES = ("unknown_object", "time_varying")
#: Families of the SMC claim (model and parameter uncertainty).
SMC_FAMILIES = ("unknown_object", "time_varying", "actuation")
#: The sliding-mode controllers and the others, compared on their drops.
SMC = ("LSMC", "FTSMC")
NON_SMC = ("RLS", "LKF")
SUPPORTED, REFUTED, CANNOT_SEPARATE = statistics.SUPPORTED, statistics.REFUTED, statistics.CANNOT_SEPARATE
#: The rules of :func:`claim_verdicts`, quoted in the report.
RULES = {
    "model-free": (
        f"per controller and family ({', '.join(MODEL_FREE_FAMILIES)}): the paired drop held(level "
        f"{VERDICT_LEVEL}) - held(nominal) over the tasks; **supported** if its 95% CI lies above "
        f"-{DROP_MARGIN * 100:.0f} points, **refuted** if it lies entirely below -{DROP_MARGIN * 100:.0f} points, "
        "otherwise **cannot separate**. A controller's word is the worse over the families "
        "(refuted > cannot separate > supported)."
    ),
    "SMC robust": (
        f"per family ({', '.join(SMC_FAMILIES)}): per task, the mean drop held(level {VERDICT_LEVEL}) - "
        f"held(nominal) of {' and '.join(SMC)} minus the mean drop of {' and '.join(NON_SMC)}; **supported** if its "
        "95% CI lies above 0 (the sliding-mode controllers lose less), **refuted** if it lies below 0 (they lose "
        "more), otherwise **cannot separate**. The claim's word is the worse over the families."
    ),
}
_ORDER = {SUPPORTED: 0, CANNOT_SEPARATE: 1, REFUTED: 2}


def perturbation_config(family: str, level: int) -> PerturbationConfig | None:
    """The env's ``perturbations`` for ``family`` at ``level``: None at level 0, else ``PerturbationConfig.level``.

    Raises:
        TypeError: if ``family`` is not a str or ``level`` not an int.
        ValueError: if ``family`` is not :data:`NOMINAL` or in ``FAMILIES``, or ``level`` not in 0..3 (0 only for
            :data:`NOMINAL`).
    """
    level = check_int(level, "level", low=0, high=3)
    if family == NOMINAL:
        if level:
            raise ValueError(f"the {NOMINAL!r} family has level 0 only, got {level}")
        return None
    family = check_choice(family, "family", FAMILIES)
    return None if level == 0 else PerturbationConfig.level(family, level)


def conditions(families: Sequence[str], levels: Sequence[int]) -> list[tuple[str, int]]:
    """The (family, level) of the episodes: ``(NOMINAL, 0)``, then each family at each level > 0."""
    return [(NOMINAL, 0)] + [(f, lev) for f in families for lev in levels if lev > 0]


class _ResetInfo(gym.Wrapper):
    """Keeps the last reset's ``info`` (``self.reset_info``); changes nothing else."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.reset_info: dict[str, Any] = {}

    def reset(self, **kwargs: Any):
        """``env.reset(**kwargs)``, its info kept."""
        obs, info = self.env.reset(**kwargs)
        self.reset_info = info
        return obs, info


def _drawn(info: dict[str, Any]) -> dict[str, float]:
    """``info["perturbation"]`` flattened: ``p_<family>_<name>``; an array as its largest absolute entry."""
    out = {}
    for family, values in (info.get("perturbation") or {}).items():
        if not isinstance(values, dict):
            continue
        for key, v in values.items():
            if isinstance(v, (bool, str)) or v is None:
                continue
            arr = np.asarray(v, dtype=np.float64)
            out[f"p_{family}_{key}"] = float(arr) if arr.ndim == 0 else float(np.max(np.abs(arr)))
    return out


def _centroid(contour: np.ndarray) -> tuple[float, float]:
    c = np.asarray(contour, dtype=np.float64).reshape(-1, 2).mean(axis=0)
    return float(c[0]), float(c[1])


def _task_job(job: tuple) -> list[dict[str, Any]]:
    """One task (object, family, level, seed): every controller's episode on one env, the task drawn once.

    The env's task cache restores the task (and the perturbation draws, which come from the same generator)
    for each controller after the first, bit for bit; ``wall_s`` / ``cpu_s`` are each episode's.
    """
    env_id, controllers, family, level, seed, max_steps = job
    env = _ResetInfo(gym.make(env_id, **EVAL_ENV_KWARGS, perturbations=perturbation_config(family, level)))
    rows = []
    try:
        for controller in controllers:
            t0, c0 = time.perf_counter(), time.process_time()
            policy = CONTROLLERS[controller].from_env(env)
            record = run_episode(env, policy, seed, policy_name=controller, max_steps=max_steps)
            row = record.summary()
            su, sv = _centroid(record.contours[0])
            gu, gv = _centroid(record.goal_contour)
            row.update(
                object=object_name(env_id),
                controller=controller,
                family=family,
                level=level,
                condition=f"{family}@{level}",
                failed=bool(record.failure),
                start_u=su, start_v=sv, goal_u=gu, goal_v=gv,
                **_drawn(env.reset_info),
                wall_s=time.perf_counter() - t0,
                cpu_s=time.process_time() - c0,
            )  # fmt: skip
            rows.append(row)
    finally:
        env.close()
    return rows


def _check_names(names: Sequence[str] | None, default: Sequence[str], what: str, known: Iterable[str]) -> list[str]:
    names = list(default) if names is None else list(names)
    if not names:
        raise ValueError(f"{what} must name at least one, got none")
    if len(set(names)) != len(names):
        raise ValueError(f"{what} names one twice: {names}")
    for name in names:
        check_choice(name, what, tuple(known))
    return names


def _check_args(objects, controllers, families, levels, n_seeds, workers, max_steps, progress):
    """Validate :func:`run_study`'s arguments (messages name them); return them normalised."""
    objects = list(shapeservo_gym.ENV_IDS) if objects is None else list(objects)
    if not objects or len(set(objects)) != len(objects):
        raise ValueError(f"objects must name at least one, each once, got {objects}")
    try:
        objects = [shapeservo_gym.resolve_env_id(o) for o in objects]
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"objects: {exc}") from None
    if len(set(objects)) != len(objects):
        raise ValueError(f"objects names one twice: {objects}")
    controllers = _check_names(controllers, CONTROLLERS, "controllers", CONTROLLERS)
    families = _check_names(families, FAMILIES, "families", FAMILIES)
    levels = list(DEFAULT_LEVELS) if levels is None else list(levels)
    for lev in levels:
        check_int(lev, "levels", low=0, high=3)
    if len(set(levels)) != len(levels):
        raise ValueError(f"levels names one twice: {levels}")
    if 0 not in levels:
        raise ValueError(f"levels must include 0 (the nominal baseline every drop is measured from), got {levels}")
    levels = sorted(levels)
    n_seeds = check_int(n_seeds, "n_seeds", low=1, high=TUNING_SEED_BASE - REPORTING_SEED_BASE)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    progress = check_bool(progress, "progress")
    return objects, controllers, families, levels, n_seeds, workers, max_steps, progress


def _map(jobs: list, workers: int, progress: bool) -> list[dict[str, Any]]:
    if workers == 1:
        return [row for j in tqdm(jobs, desc="tasks", disable=not progress) for row in _task_job(j)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        it = pool.map(_task_job, jobs, chunksize=1)
        return [row for rows in tqdm(it, total=len(jobs), desc="tasks", disable=not progress) for row in rows]


def run_study(
    out: Path,
    objects: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    families: Sequence[str] | None = None,
    levels: Sequence[int] | None = None,
    n_seeds: int = DEFAULT_N_SEEDS,
    *,
    workers: int | None = None,
    max_steps: int | None = None,
    report: Path | None = None,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Run the study and write ``out/``; return ``{"rows", "cells", "verdicts", "wall_s", "meta"}``.

    Args:
        out: Folder of ``metrics.csv``, ``cells.csv``, ``verdicts.json``, ``run.json`` and the figures.
        objects: Object names or env ids (default all six).
        controllers: Names in :data:`baselines.controllers.CONTROLLERS` (default all four), with their defaults.
        families: Names in :data:`shapeservo_gym.perturbations.FAMILIES` (default all four).
        levels: Levels in 0..3, 0 included (default :data:`DEFAULT_LEVELS`).
        n_seeds: Reporting tasks per object, seeds ``1000 ..`` (an int in [1, 1000]).
        workers: Processes (None or 0: one per core; 1: in this process).
        max_steps: Cut episodes after that many steps (smoke runs: held and IAE then mean little); None: 15 s.
        report: Also write the Markdown report there (``docs/robustness.md``).
        progress: Show a progress bar.
        command: The command line recorded in ``run.json`` and the report.

    Raises:
        TypeError: an argument of the wrong type (a name that is not a str, a bool or a float for a count).
        ValueError: an unknown or repeated name, an empty list, a count out of range, levels without 0.
    """
    objects, controllers, families, levels, n_seeds, workers, max_steps, progress = _check_args(
        objects, controllers, families, levels, n_seeds, workers, max_steps, progress
    )
    seeds = task_seeds(n_seeds)
    workers = workers or os.cpu_count() or 1
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    conds = conditions(families, levels)
    jobs = [
        (env_id, tuple(controllers), fam, lev, seed, max_steps)
        for env_id in objects for (fam, lev) in conds for seed in seeds
    ]  # fmt: skip
    t0 = time.perf_counter()
    rows = _map(jobs, workers, progress)
    wall = time.perf_counter() - t0
    rank = {x: i for i, x in enumerate([*objects, *controllers])}
    crank = {c: i for i, c in enumerate(conds)}
    rows.sort(key=lambda r: (rank[r["env_id"]], crank[(r["family"], r["level"])], rank[r["policy"]], r["seed"]))
    names = [object_name(e) for e in objects]
    cells = cells_table(rows, names, controllers, families, levels)
    verdicts = claim_verdicts(rows, controllers) if VERDICT_LEVEL in levels else []
    reporting.write_csv(rows, out / "metrics.csv")
    reporting.write_csv(cells, out / "cells.csv")
    (out / "verdicts.json").write_text(json.dumps([v.as_dict() for v in verdicts], indent=2))
    seeds_text = suite.seed_range(seeds)
    plot_vs_level(rows, controllers, families, levels, out / "held_vs_level.png", "held",
                  f"held rate, {len(names)} object(s) x {len(seeds)} tasks pooled (seeds {seeds_text})")
    plot_vs_level(rows, controllers, families, levels, out / "distance_vs_level.png", "final_contour_distance",
                  f"final contour distance, {len(names)} object(s) x {len(seeds)} tasks pooled (seeds {seeds_text})")
    plot_held_by_object(rows, names, controllers, families, levels, out / "held_by_object.png")  # fmt: skip
    meta = {
        "wall_s": wall,
        "workers": workers,
        **run_stamp(n_seeds, seeds, TUNING_SEED_BASE),
        "episodes": len(rows),
        "objects": objects,
        "controllers": controllers,
        "families": families,
        "levels": levels,
        "max_steps": max_steps,
        "command": command,
        "timing": suite.timing(rows),
    }
    reporting.write_run_json(meta, out)
    if report is not None:
        write_report(Path(report), out, rows, cells, verdicts, meta)
    return {"rows": rows, "cells": cells, "verdicts": verdicts, "wall_s": wall, "meta": meta}


# ---------------------------------------------------------------------- tables
def select(rows: Iterable[dict[str, Any]], family: str, level: int, **where: Any) -> list[dict[str, Any]]:
    """The rows of ``family`` at ``level`` (level 0: the nominal rows, whatever ``family``) matching ``where``.

    ``where`` compares columns for equality; ``object="all"`` matches every object.
    """
    fam = NOMINAL if level == 0 else family
    out = []
    for r in rows:
        if r["family"] != fam or int(r["level"]) != level:
            continue
        if all(v == "all" and k == "object" or r.get(k) == v for k, v in where.items()):
            out.append(r)
    return out


def _is_true(v: Any) -> bool:
    return v.lower() == "true" if isinstance(v, str) else bool(v)


def cell_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Episodes ``n``; ``held`` rate and ``held_count``; final contour distance ``median``/``p90`` (px);
    ``IAE`` median; ``failures`` (episodes with a failure). NaN where no episode has the value.
    """
    dist = reporting.column_stats([r.get("final_contour_distance") for r in rows])
    held = [_is_true(r.get("held")) for r in rows]
    return {
        "n": len(rows),
        "held": float(np.mean(held)) if rows else math.nan,
        "held_count": int(sum(held)),
        "distance_median": dist.median,
        "distance_p90": dist.p90,
        "IAE_median": reporting.column_stats([r.get("IAE") for r in rows]).median,
        "failures": sum(bool(r.get("failure")) for r in rows),
    }


def cells_table(
    rows: list[dict[str, Any]], names: list[str], controllers: list[str], families: list[str], levels: list[int]
) -> list[dict[str, Any]]:
    """One dict per (object or ``"all"``, controller, family, level) with :func:`cell_stats` (level 0: nominal)."""
    out = []
    for name in [*names, "all"]:
        for ctrl in controllers:
            for fam in families:
                for lev in levels:
                    g = select(rows, fam, lev, object=name, policy=ctrl)
                    if g:
                        out.append({"object": name, "controller": ctrl, "family": fam, "level": lev, **cell_stats(g)})
    return out


# ---------------------------------------------------------------------- statistics
def _held_by_task(rows, controller: str, family: str, level: int) -> dict[tuple[str, int], float]:
    out = {}
    for r in select(rows, family, level, policy=controller):
        task = (r["env_id"], int(r["seed"]))
        if task in out:
            raise ValueError(f"task {task} appears twice for {controller} at {family} level {level}")
        out[task] = 1.0 if _is_true(r.get("held")) else 0.0
    return out


def _drops(rows, controller: str, family: str, level: int) -> dict[tuple[str, int], float]:
    """Task -> held(level) - held(nominal) of ``controller``, on the tasks it ran at both."""
    at, nominal = _held_by_task(rows, controller, family, level), _held_by_task(rows, controller, family, 0)
    return {t: at[t] - nominal[t] for t in sorted(set(at) & set(nominal))}


def held_drop(
    rows: list[dict[str, Any]], controller: str, family: str, level: int = VERDICT_LEVEL, seed: int = 0
) -> statistics.PairedDifference:
    """Paired ``held(level) - held(nominal)`` of ``controller`` under ``family`` over the tasks (object, seed)."""
    d = _drops(rows, controller, family, level)
    return statistics.paired_difference(list(d.values()), [0.0] * len(d), seed=seed)


def smc_drop_difference(
    rows: list[dict[str, Any]],
    family: str,
    level: int = VERDICT_LEVEL,
    group_a: Sequence[str] = SMC,
    group_b: Sequence[str] = NON_SMC,
    seed: int = 0,
) -> statistics.PairedDifference:
    """Per task: mean drop of ``group_a`` minus mean drop of ``group_b`` (drops as :func:`held_drop`); its CI.

    Over the tasks every controller of both groups ran at both levels. Positive: ``group_a`` loses less.
    """
    drops = {c: _drops(rows, c, family, level) for c in [*group_a, *group_b]}
    common = sorted(set.intersection(*(set(d) for d in drops.values()))) if drops else []
    a = [float(np.mean([drops[c][t] for c in group_a])) for t in common]
    b = [float(np.mean([drops[c][t] for c in group_b])) for t in common]
    return statistics.paired_difference(a, b, seed=seed)


@dataclass(frozen=True)
class Verdict:
    """One claim in one scope (a controller, a family), its word, the intervals it rests on and the rule."""

    claim: str
    scope: str
    verdict: str
    evidence: dict[str, statistics.PairedDifference]
    rule: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the intervals as ``{mean, low, high, n, n_total}``."""
        ev = {k: {f.name: getattr(d, f.name) for f in fields(d)} for k, d in self.evidence.items()}
        return {"claim": self.claim, "scope": self.scope, "verdict": self.verdict, "evidence": ev, "rule": self.rule}


def model_free_word(d: statistics.PairedDifference, margin: float = DROP_MARGIN) -> str:
    """Supported if the CI of the drop lies above ``-margin``, refuted if entirely below, else cannot separate."""
    if d.n == 0:
        return CANNOT_SEPARATE
    if d.low > -margin:
        return SUPPORTED
    if d.high < -margin:
        return REFUTED
    return CANNOT_SEPARATE


def smc_word(d: statistics.PairedDifference) -> str:
    """Supported if the CI of (SMC drop - others' drop) lies above 0, refuted if below 0, else cannot separate."""
    return SUPPORTED if d.above else REFUTED if d.below else CANNOT_SEPARATE


def _worst(words: Iterable[str]) -> str:
    return max(words, key=_ORDER.__getitem__)


def _present(rows, family: str, level: int) -> set[str]:
    return {r["policy"] for r in select(rows, family, level)}


def claim_verdicts(rows: list[dict[str, Any]], controllers: Sequence[str] | None = None) -> list[Verdict]:
    """The two claims judged on ``rows`` (pooled over objects) by :data:`RULES`, at :data:`VERDICT_LEVEL`.

    Model-free: one verdict per controller (each family's word in the evidence keys, the worse as the word), for
    the families of :data:`MODEL_FREE_FAMILIES` that were run. SMC robust: one verdict per family of
    :data:`SMC_FAMILIES` that was run, then the claim overall (scope ``"all"``); left out when a controller of
    :data:`SMC` or :data:`NON_SMC` is missing.
    """
    controllers = list(controllers) if controllers is not None else sorted({r["policy"] for r in rows})
    out = []
    for ctrl in controllers:
        ev, words = {}, []
        for fam in MODEL_FREE_FAMILIES:
            if ctrl in _present(rows, fam, VERDICT_LEVEL) and ctrl in _present(rows, fam, 0):
                d = held_drop(rows, ctrl, fam)
                ev[f"{fam}: held(L{VERDICT_LEVEL}) - held(L0)"] = d
                words.append(model_free_word(d))
        if words:
            out.append(Verdict("model-free", ctrl, _worst(words), ev, RULES["model-free"]))
    family_words = []
    for fam in SMC_FAMILIES:
        present = _present(rows, fam, VERDICT_LEVEL) & _present(rows, fam, 0)
        if not set(SMC + NON_SMC) <= present:
            continue
        d = smc_drop_difference(rows, fam)
        ev = {f"{fam}: SMC drop - RLS/LKF drop": d}
        for s in SMC:
            for o in NON_SMC:
                ev[f"{fam}: {s} drop - {o} drop"] = smc_drop_difference(rows, fam, group_a=(s,), group_b=(o,))
        out.append(Verdict("SMC robust", fam, smc_word(d), ev, RULES["SMC robust"]))
        family_words.append((fam, smc_word(d), d))
    if family_words:
        ev = {f"{fam}: SMC drop - RLS/LKF drop": d for fam, _, d in family_words}
        out.append(Verdict("SMC robust", "all", _worst(w for _, w, _ in family_words), ev, RULES["SMC robust"]))
    return out


# ---------------------------------------------------------------------- figures
FAMILY_TITLES = {
    "unknown_object": "unknown object",
    "time_varying": "time-varying object",
    "camera": "camera",
    "actuation": "actuation",
}


def _curve(rows, ctrl: str, fam: str, levels: list[int], metric: str, name: str = "all"):
    ys, lo, hi = [], [], []
    for lev in levels:
        g = select(rows, fam, lev, policy=ctrl, object=name)
        if metric == "held":
            vals = np.array([1.0 if _is_true(r.get("held")) else 0.0 for r in g])
            if len(vals):
                a, b = statistics.bootstrap_mean_ci(vals, n_boot=2000)
                ys.append(vals.mean())
                lo.append(a)
                hi.append(b)
            else:
                ys.append(math.nan)
                lo.append(math.nan)
                hi.append(math.nan)
        else:
            s = reporting.column_stats([r.get(metric) for r in g])
            ys.append(max(s.median, reporting.DISTANCE_FLOOR_PX) if s.count else math.nan)
            lo.append(math.nan)
            hi.append(max(s.p90, reporting.DISTANCE_FLOOR_PX) if s.count else math.nan)
    return np.array(ys), np.array(lo), np.array(hi)


def plot_vs_level(
    rows: list[dict[str, Any]],
    controllers: list[str],
    families: list[str],
    levels: list[int],
    path: Path,
    metric: str,
    title: str = "",
) -> None:
    """One panel per family, x = level, one line per controller, pooled over objects.

    ``metric="held"``: the held rate with its bootstrap 95% CI (band); ``"final_contour_distance"``: the median
    (solid) and p90 (dashed) on a log axis, floored at ``reporting.DISTANCE_FLOOR_PX``.
    """
    fig, axes = reporting.subplots(1, len(families), figsize=(3.3 * len(families), 3.4), squeeze=False, sharey=True)
    for ax, fam in zip(axes[0], families):
        for j, ctrl in enumerate(controllers):
            color = reporting.POLICY_COLORS.get(ctrl)
            y, lo, hi = _curve(rows, ctrl, fam, levels, metric)
            x = np.asarray(levels, dtype=float) + _dodge(j, len(controllers))
            ax.plot(x, y, "o-", color=color, label=ctrl, lw=1.5, ms=4)
            if metric == "held":
                ax.fill_between(x, lo, hi, color=color, alpha=0.10, lw=0)
            else:
                ax.plot(x, hi, "--", color=color, lw=0.9, alpha=0.8)
        ax.set_title(FAMILY_TITLES.get(fam, fam), fontsize=10)
        ax.set_xticks(levels)
        ax.set_xlabel("level (0 = nominal)")
        ax.grid(alpha=0.3)
    if metric == "held":
        axes[0, 0].set_ylim(-0.02, 1.02)
        axes[0, 0].set_ylabel("held rate (band: 95% CI)")
    else:
        axes[0, 0].set_yscale("log")
        axes[0, 0].set_ylabel("final contour dist. (px)\nmedian solid, p90 dashed")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(controllers), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=100)


def _dodge(j: int, n: int, width: float = 0.12) -> float:
    """Horizontal offset of line ``j`` of ``n`` (levels are integers): overlapping lines stay visible."""
    return 0.0 if n < 2 else (j - (n - 1) / 2) * width / (n - 1)


def plot_held_by_object(
    rows: list[dict[str, Any]],
    names: list[str],
    controllers: list[str],
    families: list[str],
    levels: list[int],
    path: Path,
) -> None:
    """Held rate against level, one row of panels per object and one column per family, a line per controller."""
    fig, axes = reporting.subplots(
        len(names), len(families), figsize=(2.6 * len(families), 1.9 * len(names) + 0.6), squeeze=False,
        sharex=True, sharey=True,
    )  # fmt: skip
    for i, name in enumerate(names):
        for j, fam in enumerate(families):
            ax = axes[i, j]
            for k, ctrl in enumerate(controllers):
                ys = [cell_stats(select(rows, fam, lev, policy=ctrl, object=name))["held"] for lev in levels]
                x = np.asarray(levels, dtype=float) + _dodge(k, len(controllers))
                ax.plot(x, ys, "o-", color=reporting.POLICY_COLORS.get(ctrl), label=ctrl, lw=1.2, ms=3)
            ax.set_ylim(-0.05, 1.05)
            ax.set_xticks(levels)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(FAMILY_TITLES.get(fam, fam), fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{name}\nheld", fontsize=8)
            if i == len(names) - 1:
                ax.set_xlabel("level", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(controllers), fontsize=8, frameon=False)
    fig.suptitle("held rate per object against level", fontsize=10)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=90)


# ---------------------------------------------------------------------- the report
def describe_level(family: str, level: int) -> str:
    """Every field of ``LEVELS[family][level - 1]``, e.g. ``"delay=2, velocity_noise=0.05, scale_error=0.1"``."""
    value = LEVELS[family][level - 1]
    return ", ".join(
        f"{f.name}={v:g}" if isinstance(v, (int, float)) else f"{f.name}={v}"
        for f in fields(value)
        for v in [getattr(value, f.name)]
    )


def same_task_check(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per family: over its episodes, the largest distance (px) of the start and goal contour centroids from the
    nominal episode of the same (object, controller, seed), the largest ``|initial_error - nominal's|``, the
    ``episodes`` compared, how many are ``identical`` to the nominal one (same IAE, final ||e1|| and distance)
    and, under ``objects``, object -> one such flag per episode.
    """
    nominal = {(r["env_id"], r["policy"], int(r["seed"])): r for r in rows if r["family"] == NOMINAL}
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        if r["family"] == NOMINAL:
            continue
        n = nominal.get((r["env_id"], r["policy"], int(r["seed"])))
        if n is None:
            continue
        e = out.setdefault(r["family"], {"start_px": 0.0, "goal_px": 0.0, "initial_error": 0.0, "episodes": 0,
                                        "identical": 0})
        e["start_px"] = max(e["start_px"], math.hypot(float(r["start_u"]) - float(n["start_u"]),
                                                      float(r["start_v"]) - float(n["start_v"])))
        e["goal_px"] = max(e["goal_px"], math.hypot(float(r["goal_u"]) - float(n["goal_u"]),
                                                    float(r["goal_v"]) - float(n["goal_v"])))
        e["initial_error"] = max(e["initial_error"], abs(float(r["initial_error"]) - float(n["initial_error"])))
        e["episodes"] += 1
        same = all(float(r[k]) == float(n[k]) for k in ("IAE", "final_error", "final_contour_distance"))
        e["identical"] += same
        e.setdefault("objects", {}).setdefault(r["object"], []).append(same)
    return out


def _pct(x: float) -> str:
    return "—" if not np.isfinite(x) else f"{x:.0%}"


def overview_table(cells: list[dict[str, Any]], controllers: list[str], families: list[str], levels: list[int],
                   name: str = "all") -> str:
    """Controller x family rows: held rate (count) and median final contour distance per level."""
    idx = {(c["object"], c["controller"], c["family"], c["level"]): c for c in cells}
    header = ["controller", "family", *(f"held L{lev}" for lev in levels), *(f"dist. L{lev} (px)" for lev in levels)]
    table = []
    for ctrl in controllers:
        for fam in families:
            cs = [idx.get((name, ctrl, fam, lev)) for lev in levels]
            held = [rate_cell(c["held_count"], c["n"]) if c else "—" for c in cs]
            dist = [f"{c['distance_median']:.1f}" if c else "—" for c in cs]
            table.append([ctrl, fam, *held, *dist])
    return md_table(header, table)


def drops_table(rows: list[dict[str, Any]], controllers: list[str], families: list[str], levels: list[int]) -> str:
    """Paired held-rate drop ``held(level) - held(nominal)``, mean [95% CI] (tasks), per controller, family, level."""
    lv = [lev for lev in levels if lev > 0]
    table = [
        [ctrl, fam, *(held_drop(rows, ctrl, fam, lev).text("{:+.0%}") for lev in lv)]
        for ctrl in controllers
        for fam in families
    ]
    return md_table(["controller", "family", *(f"L{lev} - L0" for lev in lv)], table)


def object_table(cells: list[dict[str, Any]], name: str) -> str:
    """Every cell of one object (or ``"all"``): held, distance median / p90, IAE median, failures."""
    header = ["controller", "family", "level", "episodes", "held", "contour dist. median (px)",
              "contour dist. p90 (px)", "IAE median", "failures"]  # fmt: skip
    table = [
        [c["controller"], c["family"], c["level"], c["n"], f"{_pct(c['held'])} ({c['held_count']})",
         f"{c['distance_median']:.1f}", f"{c['distance_p90']:.1f}", f"{c['IAE_median']:.3f}", c["failures"]]
        for c in cells
        if c["object"] == name
    ]  # fmt: skip
    return md_table(header, table)


def drawn_table(rows: list[dict[str, Any]], families: list[str], levels: list[int]) -> str:
    """Range (min-max) over the episodes of each value drawn at reset (``p_<family>_<name>``), per family and level."""
    table = []
    for fam in families:
        for lev in [lev for lev in levels if lev > 0]:
            g = select(rows, fam, lev)
            keys = sorted({k for r in g for k in r if k.startswith(f"p_{fam}_")})
            for k in keys:
                vals = reporting.finite_values([r.get(k) for r in g])
                if len(vals) and np.any(vals != 0.0):  # a value never drawn (the ramp's period) is left out
                    table.append([fam, lev, k[len(f"p_{fam}_"):], f"{vals.min():.3g}", f"{vals.max():.3g}"])
    return md_table(["family", "level", "drawn value", "min", "max"], table)


def _verdict_table(verdicts: list[Verdict]) -> str:
    """One row per verdict: claim, scope, the word (bold) and its evidence, mean [95% CI] (tasks)."""
    table = [
        [v.claim, v.scope, f"**{v.verdict}**", "; ".join(f"{k} {d.text('{:+.1%}')}" for k, d in v.evidence.items())]
        for v in verdicts
    ]
    return md_table(["claim", "scope", "verdict", "evidence: mean [95% CI] (tasks)"], table)


def _rate(rows: list[dict[str, Any]]) -> float:
    return cell_stats(rows)["held"] if rows else math.nan


def headline_lines(rows, controllers: list[str], families: list[str], levels: list[int]) -> list[str]:
    """Sentences generated from the pooled held rates (nominal, strongest level) and the verdict words."""
    top = max(levels)
    nominal = {c: _rate(select(rows, NOMINAL, 0, policy=c)) for c in controllers}
    parts = [
        "Nominal held rate (all objects pooled): "
        + ", ".join(f"{c} {_pct(nominal[c])}" for c in controllers) + "."
    ]
    if top > 0:
        for fam in families:
            at = {c: _rate(select(rows, fam, top, policy=c)) for c in controllers}
            parts.append(
                f"Under {fam} at level {top}: "
                + ", ".join(f"{c} {_pct(at[c])} ({at[c] - nominal[c]:+.0%})" for c in controllers)
                + "."
            )
    return [" ".join(parts), ""]


def _verdict_summary(verdicts: list[Verdict], rows: list[dict[str, Any]]) -> list[str]:
    """One generated sentence per claim: the words per scope, and a note where a nominal rate is low."""
    out = []
    mf = [v for v in verdicts if v.claim == "model-free"]
    if mf:
        words = "; ".join(
            f"{v.scope}: {v.verdict} (nominal held {_pct(_rate(select(rows, NOMINAL, 0, policy=v.scope)))})"
            for v in mf
        )
        low = [v.scope for v in mf if _rate(select(rows, NOMINAL, 0, policy=v.scope)) < 0.5]
        note = (f" Nominal held rate below 50% for {', '.join(low)}: a small drop there says little, there was "
                "little to lose." if low else "")  # fmt: skip
        out += [f"**Model-free claim** (level {VERDICT_LEVEL}): {words}.{note}", ""]
    smc = [v for v in verdicts if v.claim == "SMC robust"]
    if smc:
        words = "; ".join(f"{v.scope}: {v.verdict}" for v in smc)
        smc_rate = _rate([r for c in SMC for r in select(rows, NOMINAL, 0, policy=c)])
        other_rate = _rate([r for c in NON_SMC for r in select(rows, NOMINAL, 0, policy=c)])
        out += [f"**SMC-robust claim** (level {VERDICT_LEVEL}): {words}. Nominal held rate, from which the drops are "
                f"measured: {' and '.join(SMC)} {_pct(smc_rate)}, {' and '.join(NON_SMC)} {_pct(other_rate)}.", ""]
    return out


def write_report(path: Path, out: Path, rows, cells, verdicts: list[Verdict], meta: dict[str, Any]) -> None:
    """``docs/robustness.md``: header, protocol and levels, headline figures and table, verdicts, details."""
    rel = os.path.relpath(out, path.parent)
    names = [object_name(e) for e in meta["objects"]]
    controllers, families, levels, seeds = meta["controllers"], meta["families"], meta["levels"], meta["seeds"]
    command = meta.get("command") or f"python scripts/robustness.py --out {out} --report {path}"
    same = same_task_check(rows)
    parts = [
        "# Robustness study: the reference controllers under each perturbation family",
        "",
        generated_by(command, meta, wall_detail=f" ({meta['wall_s'] / 60:.1f} min)"),
        "",
        f"**Seeds.** The reporting seeds {suite.seed_range(seeds)} ({len(seeds)} task"
        f"{'s' if len(seeds) > 1 else ''} per object, `baselines.evaluation.task_seeds`), the same for every "
        f"controller, family and level. Nothing here was tuned (the controllers' defaults were chosen on the tuning "
        f"seeds {meta['tuning_seed_base']}+). **Every number on this page is a rate, a median or a p90 over those "
        f"tasks** (per object: {len(seeds)} episodes a cell; pooled: {len(names)} objects x {len(seeds)} tasks), or a "
        "mean of per-task differences with its bootstrap 95% CI.",
        "",
        f"**Protocol.** Objects {', '.join(names)}; controllers {', '.join(controllers)} with their defaults "
        "(`CONTROLLERS[name].from_env(env)`); episodes through `baselines.evaluation.run_episode` on "
        "`gym.make(id, terminate_on_success=False, perturbations=...)`, the full 15 s horizon. Level 0 is "
        "`perturbations=None` (the evaluation's env, one run shared by every family); level k of a family is "
        "`PerturbationConfig.level(family, k)` (`shapeservo_gym.perturbations`), the other families off:",
        "",
        md_table(
            ["family", "level", "parameters"],
            [[fam, lev, describe_level(fam, lev)] for fam in families for lev in levels if lev > 0],
        ),
    ]
    parts += [
        "",
        "**Same tasks.** A task is (object, seed). Largest distance over the episodes of a family from the nominal "
        "episode of the same object, controller and seed (start and goal contour centroids, px; initial ||e1||):",
        "",
        md_table(
            ["family", "episodes", "start centroid (px)", "goal centroid (px)", "initial error",
             "identical to nominal"],
            [[f, s["episodes"], f"{s['start_px']:.3g}", f"{s['goal_px']:.3g}", f"{s['initial_error']:.3g}",
              s["identical"]] for f, s in same.items()],
        ),
        "",
        "*Identical to nominal*: the same IAE, final ||e1|| and final contour distance as the nominal episode, to "
        "the last bit." + "".join(
            f" Every {f} episode of {', '.join(objs)} is identical to nominal."
            for f, s in same.items()
            for objs in [[o for o, flags in s.get("objects", {}).items() if all(flags)]]
            if objs
        ),
        "",
        "The unknown object is drawn before the start and goal (they are sampled on the perturbed object), so its "
        "tasks share the seed, not the shapes; the other families draw after the goal. The camera's calibration error "
        "and occluding patch change the observed contours (the start's through the patch too), not the object.",
        "",
    ]  # fmt: skip
    if meta.get("max_steps"):
        parts += [f"**Episodes cut at {meta['max_steps']} steps** (a smoke run): held and IAE mean little.", ""]
    parts += [
        "## Headline",
        "",
        *headline_lines(rows, controllers, families, levels),
        f"![held rate against level]({rel}/held_vs_level.png)",
        "",
        f"![final contour distance against level]({rel}/distance_vs_level.png)",
        "",
        "All objects pooled; held rate (count) and median final contour distance (px) per level:",
        "",
        overview_table(cells, controllers, families, levels),
        "",
        "## Verdicts on the paper's claims",
        "",
        "From paired bootstrap 95% CIs over the tasks (object, seed), all objects pooled "
        f"(`baselines.statistics.paired_difference`, {statistics.DEFAULT_N_BOOT:,} resamples, seed 0), at level "
        f"{VERDICT_LEVEL}. A held-rate difference is in points (a rate of 0/1 per task). Rules "
        "(`baselines.robustness_study.RULES`):",
        "",
        f"- *model-free* — \"the controllers need no model and suit objects with anisotropic and time-varying "
        f"physical properties\": {RULES['model-free']}",
        "- *SMC robust* — \"sliding-mode control is robust to model and parameter uncertainty\": "
        f"{RULES['SMC robust']}",
        "",
    ]
    if verdicts:
        parts += [_verdict_table(verdicts), "", *_verdict_summary(verdicts, rows)]
    else:
        parts += [f"No verdict: level {VERDICT_LEVEL} was not run.", ""]
    parts += [
        "## Held-rate drops at every level",
        "",
        "Paired over the tasks, all objects pooled: held(level) - held(nominal), mean [95% CI] (tasks).",
        "",
        drops_table(rows, controllers, families, levels),
        "",
        "## Per object",
        "",
        f"![held rate per object]({rel}/held_by_object.png)",
        "",
        "Each cell: the episodes of one (object, controller, family, level); level 0 is the nominal run, the same "
        "for every family. IAE = sum ||e1|| dt.",
        "",
    ]
    for name in names:
        parts += [f"### {name}", "", object_table(cells, name), ""]
    parts += [
        "## Drawn perturbations",
        "",
        "What each family drew at reset (`info[\"perturbation\"]`; an array as its largest absolute entry), range "
        "over the episodes. The unknown object's stiffness factor is capped where the springs would be too stiff "
        "for the substep.",
        "",
        drawn_table(rows, families, levels),
        "",
        "## Time",
        "",
        f"{run_line(meta)}. Each task (object, family@level, seed) was drawn once and every controller's reset "
        "restored it from the env's task cache (bit for bit). Per episode (one worker; the reset, the episode and its "
        "metrics), the condition being family@level:",
        "",
        suite.timing_table(meta),
        "",
        "Data: `metrics.csv` (one row per episode), `cells.csv` (the tables), `verdicts.json`, `run.json` in "
        f"`{rel}/`.",
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts))

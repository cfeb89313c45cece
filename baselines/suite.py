"""The project's main job: conditions x objects x policies x seeds, scored and written to a results folder.

``run_evaluation`` runs every (condition, object, seed) task as one job of a process pool: the task is drawn once
and every policy's episode on it runs through :func:`baselines.evaluation.run_episode` on the same env, whose
task cache restores the task for each (bit for bit the episode of a fresh env), then writes ``metrics.csv``
(one row per episode, with its ``condition``, ``difficulty`` and ``features`` columns), one Markdown file of
tables per object, the figures, ``run.json`` and optionally the ``results.md`` report (as ``docs/results.md``).

The conditions (:data:`CONDITIONS`, selected on the command line by ``--difficulties`` and ``--features``):

==============  ===============  ========================  ===============================================
condition       goal difficulty  features                  policies
==============  ===============  ========================  ===============================================
``default``     ``"default"``    ``"moments"`` (paper)     the four controllers, Oracle-J, Oracle-pose,
                                                           Oracle-FTSMC; the controllers' Jacobian error
``hard``        ``"hard"``       ``"moments"``             the four controllers, Oracle-pose, Oracle-FTSMC
``reflection``  ``"default"``    ``"moments_reflection"``  the four controllers, Oracle-J, Oracle-pose
==============  ===============  ========================  ===============================================

Seeds: the reporting seeds ``1000 ..`` (:func:`baselines.evaluation.task_seeds`), 30 per object by default;
every default was chosen on the tuning seeds ``2000 ..`` only. All policies of a condition run on the same
tasks, so the report compares them paired (:mod:`baselines.statistics`).

Time budget: the default main job must stay under 10 minutes on the project's 2-core VM. Measured on the
AVX-512 AMD EPYC VM (2026-12-24, CPU seconds per episode, reset and metrics included): a controller 0.12 s; a
controller whose Jacobian estimate is compared with the quasi-static oracle every 150 steps 0.30 s (three oracle
calls, each 12 scene copies settled 90 steps, about 60 ms); Oracle-J 1.03 s with ``refresh=30`` (about 3x that
with its default 10; it never holds, so it calls the oracle all episode); Oracle-FTSMC 0.40 s (it calls the oracle
only while its law acts); Oracle-pose 0.11 s. By default:

* the oracles run on all :data:`DEFAULT_ORACLE_SEEDS` = 30 reporting seeds of each object (the controllers'
  tasks: the comparisons stay paired, and each target of issue #11 is set beside the same criterion for the
  oracle that bounds it on the same tasks), each on the conditions of :data:`CONDITIONS` whose targets it
  bounds: Oracle-J (``refresh=30``, :data:`ORACLE_KWARGS`) on the default goals and the reflection-aware
  features, Oracle-FTSMC on the default and the hard goals, Oracle-pose on all three;
* the controllers' Jacobian error is measured on the ``default`` condition only, on the first
  :data:`DEFAULT_JACOBIAN_SEEDS` = 10 seeds, every :data:`DEFAULT_ORACLE_EVERY` = 150 steps (at 5, 10 and 15 s);
* the expensive jobs are queued first so that the pool's tail is short.

That is about 880 CPU seconds (Oracle-J 43 % of it); the wall time of the committed run is in ``docs/results.md``
(section Time). With Oracle-J on the hard goals as well it took 546 s of wall time on the two cores, 557 s with the
figures, too near the budget; the host's speed varies by a factor of about 3 from hour to hour (README, Speed), so a
busy host can exceed 10 minutes (``--oracle-seeds 10``: about half the CPU time). Before 2026-12-24 the oracles ran
on the first 10 seeds, the reflection-aware condition had none and there was no Oracle-FTSMC (228 s on the same
VM). Since the jobs became one per task, each task is drawn once instead of once per policy (a cable draw costs
about 175 env steps, a restored one a few), which ``run.json`` records as ``tasks`` and ``task_draw_s``.
"""

from __future__ import annotations

import math
import os
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines import jobs as job_runner
from baselines import reporting, statistics
from baselines.controllers import CONTROLLERS
from baselines.controllers.base import HOLD_FRACTION
from baselines.controllers.object_defaults import object_defaults
from baselines.controllers.oracles import ORACLES
from baselines.evaluation import EVAL_ENV_KWARGS, REPORTING_SEED_BASE, TUNING_SEED_BASE, run_episode, task_seeds
from baselines.markdown import generated_by, md_table, run_line, run_stamp
from shapeservo_gym import metrics, object_name
from shapeservo_gym.validation import check_bool, check_choice, check_int

#: Reporting tasks per object in the main job (seeds 1000-1029).
DEFAULT_N_SEEDS = 30
#: Steps between two comparisons of a controller's Jacobian estimate with the quasi-static oracle.
DEFAULT_ORACLE_EVERY = 150
#: The oracles run on the first this many reporting seeds of each object (the controllers' tasks, so
#: they stay paired): all 30 by default, so that every target's limit is measured on its own tasks.
DEFAULT_ORACLE_SEEDS = 30
#: The controllers' Jacobian error is measured on the first this many reporting seeds (the time budget).
DEFAULT_JACOBIAN_SEEDS = 10
#: Options of the oracles in the suite. Oracle-J refreshes its quasi-static Jacobian every 30 steps
#: (1 s) instead of its default 10: on the tuning seeds 2000-2002 of the six objects (default goals) both
#: held 17 of 18 tasks with similar final contour distances, at 2.2-3.0x less CPU time.
ORACLE_KWARGS: dict[str, dict[str, Any]] = {"Oracle-J": {"refresh": 30}}


@dataclass(frozen=True)
class Condition:
    """One evaluation condition: env options (goal difficulty, feature set) and who runs on it."""

    name: str
    difficulty: str  #: the env's ``goal_difficulty``
    features: str  #: the env's ``features``
    oracles: tuple[str, ...]  #: the oracles that run on it too (of those a run asks for)
    jacobian_error: bool  #: the controllers' Jacobian error is measured on it (costly: oracle calls)
    description: str

    def oracle_list(self, oracles: list[str]) -> list[str]:
        """Those of ``oracles`` that run on this condition, in ``oracles``' order."""
        return [o for o in oracles if o in self.oracles]

    def env_kwargs(self) -> dict[str, Any]:
        """The env's keyword arguments: :data:`EVAL_ENV_KWARGS` plus difficulty and features."""
        return {**EVAL_ENV_KWARGS, "goal_difficulty": self.difficulty, "features": self.features}


#: The main job's conditions, in report order. Oracle-J bounds the default goals' targets of every controller
#: and the reflection-aware ones; Oracle-FTSMC (FTSMC's law on the true Jacobian) bounds FTSMC's held targets, on
#: the default and the hard goals; Oracle-pose runs everywhere (the module doc has the time budget).
CONDITIONS: tuple[Condition, ...] = (
    Condition(
        "default",
        "default",
        "moments",
        ("Oracle-J", "Oracle-pose", "Oracle-FTSMC"),
        True,
        "default goals, the paper's features",
    ),
    Condition(
        "hard",
        "hard",
        "moments",
        ("Oracle-pose", "Oracle-FTSMC"),
        False,
        "hard goals (larger displacements), the paper's features",
    ),
    Condition(
        "reflection",
        "default",
        "moments_reflection",
        ("Oracle-J", "Oracle-pose"),
        False,
        "default goals, reflection-aware features (signed phi_7)",
    ),
)
DIFFICULTIES = tuple(dict.fromkeys(c.difficulty for c in CONDITIONS))
FEATURE_SETS = tuple(dict.fromkeys(c.features for c in CONDITIONS))


def select_conditions(difficulties: list[str] | None = None, features: list[str] | None = None) -> list[Condition]:
    """The conditions whose difficulty is in ``difficulties`` and feature set in ``features`` (None: all).

    Raises:
        TypeError: if a name is not a str.
        ValueError: if a name is not one of :data:`DIFFICULTIES` / :data:`FEATURE_SETS`, or no condition has
            both.
    """
    for given, known, what in ((difficulties, DIFFICULTIES, "difficulties"), (features, FEATURE_SETS, "features")):
        for name in given or ():
            check_choice(name, what, known)
    out = [
        c
        for c in CONDITIONS
        if (difficulties is None or c.difficulty in difficulties) and (features is None or c.features in features)
    ]
    if not out:
        raise ValueError(f"no condition has difficulty in {difficulties} and features in {features}")
    return out


def make_policy(name: str, env: gym.Env) -> Any:
    """A controller (:data:`CONTROLLERS`) or an oracle (:data:`ORACLES`) built on ``env``.

    Raises:
        TypeError: if ``name`` is not a str.
        ValueError: if it names neither a controller nor an oracle.
    """
    check_choice(name, "name", (*CONTROLLERS, *ORACLES))
    if name in CONTROLLERS:
        return CONTROLLERS[name].from_env(env)
    return ORACLES[name].from_env(env, **ORACLE_KWARGS.get(name, {}))


def _task_job(job: tuple) -> dict[str, Any]:
    """One task (condition, object, seed): every policy's episode on one env, the task drawn once.

    The first ``reset(seed=seed)`` draws the task; each policy's episode then resets to it again, which the
    env's task cache restores bit for bit (:mod:`shapeservo_gym.envs.task_cache`), so every episode is the
    one a fresh env would give. ``wall_s`` / ``cpu_s`` of a row are its episode's, the restored reset
    included; the draw is the job's ``draw_s``.
    """
    cond, env_id, names, seed, oracle_every, keep_curves, max_steps = job
    t0 = time.perf_counter()
    env = gym.make(env_id, **cond.env_kwargs())
    out: dict[str, Any] = {"episodes": []}
    try:
        env.reset(seed=seed)
        out["draw_s"] = time.perf_counter() - t0
        for name in names:
            t0, c0 = time.perf_counter(), time.process_time()
            policy = make_policy(name, env)
            record = run_episode(env, policy, seed, policy_name=name, oracle_every=oracle_every, max_steps=max_steps)
            row = record.summary()
            row.update(
                condition=cond.name,
                difficulty=cond.difficulty,
                features=cond.features,
                object=object_name(env_id),
                wall_s=time.perf_counter() - t0,
                cpu_s=time.process_time() - c0,
            )
            out["episodes"].append({"row": row, "curves": record.curves() if keep_curves else None})
    finally:
        env.close()
    return out


#: Relative cost of an episode per policy, to queue the expensive tasks first (measured, see the module doc).
_COST = {"Oracle-J": 4.0, "Oracle-FTSMC": 3.0}


def feature_motion(env_id: str = "ElasticCable", n_shapes: int = 100, seed: int = 0) -> np.ndarray:
    """Features of ``n_shapes`` shapes along a slow continuous two-gripper motion (paper Sect. VI-A)."""
    env = gym.make(shapeservo_gym.resolve_env_id(env_id), max_episode_steps=100_000)
    env.reset(seed=seed)
    feats = []
    for k in range(n_shapes * 3):
        phase = 2 * np.pi * k / (n_shapes * 3)
        action = np.array(
            [
                0.6 * np.cos(phase),
                0.4 * np.sin(phase),
                0.5 * np.sin(2 * phase),
                -0.6 * np.cos(phase),
                0.4 * np.cos(phase),
                -0.5 * np.sin(phase),
            ],
            dtype=np.float32,
        )
        _, _, terminated, _, info = env.step(action)
        if k % 3 == 0:
            feats.append(info["features"])
        if terminated and info["failure"] is not None:
            break
    env.close()
    return np.array(feats)


def embed(features: np.ndarray, seed: int = 0) -> tuple[np.ndarray, str]:
    """2-D t-SNE (scikit-learn) of the feature vectors, as in the paper's Fig. 44."""
    from sklearn.manifold import TSNE

    perplexity = min(30.0, max(5.0, (len(features) - 1) / 3))
    return TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca").fit_transform(features), "t-SNE"


def run_evaluation(
    out: Path,
    objects: list[str] | None = None,
    controllers: list[str] | None = None,
    n_seeds: int = DEFAULT_N_SEEDS,
    workers: int | None = None,
    oracle_every: int = DEFAULT_ORACLE_EVERY,
    report: Path | None = None,
    progress: bool = True,
    *,
    oracles: list[str] | None = None,
    difficulties: list[str] | None = None,
    features: list[str] | None = None,
    max_steps: int | None = None,
    oracle_seeds: int = DEFAULT_ORACLE_SEEDS,
    jacobian_seeds: int = DEFAULT_JACOBIAN_SEEDS,
    command: str | None = None,
    backend: str = "local",
    address: str | None = None,
    first_seed: int = 0,
) -> dict[str, Any]:
    """Run the suite and write ``out/``; return ``{"rows", "stats", "wall_s", "conditions"}``.

    ``objects``: env ids (default all six); ``controllers``, ``oracles``: names (default all; ``[]``: none);
    ``difficulties``, ``features``: select :data:`CONDITIONS`; ``oracle_every``: Jacobian-error cadence on
    the conditions that measure it, on the oracles' seeds (0: never); ``max_steps``: cut episodes short
    (smoke tests only: held, t_s and the IAE then mean little); ``oracle_seeds``: the oracles run on the
    first that many of the ``n_seeds`` reporting seeds; ``jacobian_seeds``: the Jacobian error is measured on the first
    that many. ``first_seed``: the reporting seeds start at ``1000 + first_seed`` (default 0, the main job's; 30
    replicates it on 30 other reporting tasks per object, :func:`baselines.evaluation.task_seeds`). ``stats`` maps
    a condition name to :func:`reporting.aggregate`.
    ``workers``: processes (None or 0: one per core). ``backend``: ``"local"`` (a process pool) or ``"ray"`` (one
    Ray task per task; ``address``: a cluster, None: a local Ray with ``workers`` CPUs), same rows either way
    (:func:`baselines.jobs.map_jobs`).

    Raises:
        TypeError: if an argument has the wrong type (a name that is not a str, a bool or a float for a count).
        ValueError: if a name is unknown, a count is out of range, or there is nothing to run.
    """
    objects = objects or list(shapeservo_gym.ENV_IDS)
    controllers = list(CONTROLLERS) if controllers is None else list(controllers)
    oracles = list(ORACLES) if oracles is None else list(oracles)
    for names, known, what in ((controllers, CONTROLLERS, "controllers"), (oracles, ORACLES, "oracles")):
        for name in names:
            check_choice(name, what, known)
    if not controllers and not oracles:
        raise ValueError("nothing to run: no controller and no oracle")
    first_seed = check_int(first_seed, "first_seed", low=0, high=TUNING_SEED_BASE - REPORTING_SEED_BASE - 1)
    n_seeds = check_int(n_seeds, "n_seeds", low=1, high=TUNING_SEED_BASE - REPORTING_SEED_BASE - first_seed)
    oracle_every = check_int(oracle_every, "oracle_every", low=0)
    oracle_seeds = check_int(oracle_seeds, "oracle_seeds", low=1)
    jacobian_seeds = check_int(jacobian_seeds, "jacobian_seeds", low=1)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    progress = check_bool(progress, "progress")
    job_runner.check_backend(backend, address)
    if backend == "ray":
        job_runner.import_ray()  # a missing `ray` extra stops the run before anything is written
    for env_id in objects:
        gym.spec(env_id)
    conditions = select_conditions(difficulties, features)
    seeds = task_seeds(n_seeds, first_seed)
    oracle_seed_set = set(seeds[:oracle_seeds])
    jacobian_seed_set = set(seeds[:jacobian_seeds])
    jobs = [
        (
            cond,
            env_id,
            tuple(
                name
                for name in controllers + cond.oracle_list(oracles)
                if name not in ORACLES or seed in oracle_seed_set
            ),
            seed,
            oracle_every if cond.jacobian_error and seed in jacobian_seed_set else 0,
            seed == seeds[0],
            max_steps,
        )
        for cond in conditions
        for env_id in objects
        for seed in seeds
    ]
    jobs.sort(key=lambda j: -sum(_COST.get(name, 1.0) for name in j[2]))  # stable: the expensive tasks first
    workers = workers or os.cpu_count() or 1
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    done = job_runner.map_jobs(
        _task_job, jobs, workers=workers, backend=backend, address=address, progress=progress, desc="tasks"
    )
    wall = time.perf_counter() - t0
    results = [episode for task in done for episode in task["episodes"]]
    rank = {x: i for i, x in enumerate([c.name for c in conditions] + objects + controllers + oracles)}
    results.sort(
        key=lambda r: (
            rank[r["row"]["condition"]],
            rank[r["row"]["env_id"]],
            rank[r["row"]["policy"]],
            r["row"]["seed"],
        )
    )
    rows = [r["row"] for r in results]
    reporting.write_csv(rows, out / "metrics.csv")
    stats, tables = _write_figures_and_tables(out, results, objects, controllers, oracles, conditions)
    meta = {
        "wall_s": wall,
        "workers": workers,
        "backend": backend,
        **run_stamp(n_seeds, seeds, TUNING_SEED_BASE),
        "episodes": len(rows),
        "tasks": len(jobs),
        "task_draw_s": float(sum(task["draw_s"] for task in done)),
        "conditions": [c.name for c in conditions],
        "first_seed": first_seed,
        "oracle_every": oracle_every,
        "oracle_seeds": sorted(oracle_seed_set),
        "jacobian_seeds": sorted(jacobian_seed_set),
        "oracle_kwargs": {o: ORACLE_KWARGS.get(o, {}) for o in oracles},
        "object_defaults": {object_name(o): opts for o in objects if (opts := object_defaults(object_name(o)))},
        "max_steps": max_steps,
        "command": command,
        "timing": timing(rows),
    }
    reporting.write_run_json(meta, out)
    if report is not None:
        write_report(report, out, objects, controllers, oracles, conditions, rows, stats, tables, meta)
    return {"rows": rows, "stats": stats, "wall_s": wall, "conditions": [c.name for c in conditions]}


def _write_figures_and_tables(out, results, objects, controllers, oracles, conditions):
    """Per-object tables and the figures; returns (stats per condition, tables per condition and env id)."""
    rows = [r["row"] for r in results]
    by_cond = {c.name: [r for r in rows if r["condition"] == c.name] for c in conditions}
    stats = {name: reporting.aggregate(cond_rows) for name, cond_rows in by_cond.items()}
    names = [object_name(e) for e in objects]
    curves: dict[str, dict[str, dict[str, dict]]] = {c.name: {n: {} for n in names} for c in conditions}
    for r in results:
        if r["curves"] is not None:
            curves[r["row"]["condition"]][r["row"]["object"]][r["row"]["policy"]] = r["curves"]
    tables: dict[str, dict[str, str]] = {c.name: {} for c in conditions}
    for env_id, name in zip(objects, names):
        parts = []
        for cond in conditions:
            policies = controllers + cond.oracle_list(oracles)
            tables[cond.name][env_id] = reporting.markdown_table(env_id, stats[cond.name], policies)
            parts += [f"### {env_id}: {cond.name} ({cond.description})", "", tables[cond.name][env_id], ""]
        (out / f"table_{name}.md").write_text("\n".join(parts))
        first = conditions[0].name
        reporting.plot_error_curves(env_id, curves[first][name], out / f"errors_{name}.png")
        reporting.plot_contour_trajectories(env_id, curves[first][name], out / f"contours_{name}.png")
    for cond in conditions:
        policies = controllers + cond.oracle_list(oracles)
        label = f"{cond.name}: {cond.description}"
        reporting.plot_held_and_distance(by_cond[cond.name], names, policies, out / f"held_{cond.name}.png", label)
        reporting.plot_final_contours(curves[cond.name], out / f"final_contours_{cond.name}.png", label, mirror=True)
    feats = feature_motion()
    embedding, method = embed(feats)
    reporting.plot_feature_profiles(feats, embedding, method, out / "feature_profiles.png")
    return stats, tables


def timing(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, float]]]:
    """Condition -> policy -> episodes, median and total wall and CPU seconds per episode (one worker)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["condition"], r["policy"])].append(r)
    out: dict[str, dict[str, dict[str, float]]] = defaultdict(dict)
    for (cond, policy), g in groups.items():
        wall = np.array([r["wall_s"] for r in g])
        cpu = np.array([r["cpu_s"] for r in g])
        out[cond][policy] = {
            "episodes": len(g),
            "median_wall_s": float(np.median(wall)),
            "median_cpu_s": float(np.median(cpu)),
            "total_cpu_s": float(cpu.sum()),
        }
    return dict(out)


# ---------------------------------------------------------------------- the written report
def held_overview(rows: list[dict[str, Any]], names: list[str], policies: list[str], header: str = "policy") -> str:
    """Held rate (count) per policy (rows, oracles † last) and object (columns), and over all objects.

    ``header``: the title of the first column.
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["object"], r["policy"])].append(r)
        groups[("all", r["policy"])].append(r)
    oracles = {p for p in policies if any(reporting.is_oracle_row(r) for r in groups.get(("all", p), []))}
    table = [
        [reporting.policy_label(p, p in oracles), *(reporting.rate_cell(groups.get((n, p), []), "held")
                                                    for n in names + ["all"])]
        for p in reporting.order_policies([p for p in policies if ("all", p) in groups], oracles)
    ]  # fmt: skip
    return md_table([header, *names, "all"], table)


PAIRS = (("FTSMC", "LSMC"), ("FTSMC", "RLS"), ("FTSMC", "LKF"), ("LSMC", "RLS"), ("LSMC", "LKF"), ("RLS", "LKF"))


def pairwise_table(rows: list[dict[str, Any]], controllers: list[str], seed: int = 0) -> str:
    """Paired differences A - B (mean [95% CI] (pairs)) of held, IAE, t_d, t_s for the paper's pairs."""
    table = []
    for a, b in PAIRS:
        if a not in controllers or b not in controllers:
            continue
        cells = []
        for m in statistics.COMPARED_METRICS:
            d = statistics.compare_policies(rows, a, b, m, seed=seed)
            cells.append(d.text("{:+.0%}" if m == "held" else "{:+.3f}"))
        table.append([f"{a} - {b}", *cells])
    return md_table(["A - B", "held rate", "IAE", "t_d (s)", "t_s (s)"], table)


def claims_section(rows: list[dict[str, Any]], difficulty: str, controllers: list[str]) -> list[str]:
    """The claims table of one difficulty (paper's features), then the pairwise differences."""
    sel = [
        r for r in rows if r["difficulty"] == difficulty and r["features"] == "moments" and r["policy"] in controllers
    ]
    if not sel:
        return []
    verdicts = statistics.claim_verdicts(sel)
    n_tasks = len({(r["env_id"], r["seed"]) for r in sel})
    parts = [
        f"### {difficulty} goals",
        "",
        f"Pooled over {len({r['env_id'] for r in sel})} objects, {n_tasks} tasks.",
        "",
        md_table(
            ["claim (paper)", "verdict", "evidence: paired difference, mean [95% CI] (pairs)"],
            [
                [v.claim, f"**{v.verdict}**", "; ".join(f"{k} {d.text('{:+.3f}')}" for k, d in v.evidence.items())]
                for v in verdicts
            ],
        ),
    ]
    parts += ["", pairwise_table(sel, controllers), ""]
    return parts


def _best_controller(rows: list[dict[str, Any]], controllers: list[str]) -> str | None:
    """The controller with the highest held rate, ties by the lower median final contour distance."""

    def key(p: str) -> tuple[float, float]:
        g = [r for r in rows if r["policy"] == p]
        held = reporting.column_stats([r.get("held") for r in g]).mean
        dist = reporting.column_stats([r.get("final_contour_distance") for r in g]).median
        return (-held if np.isfinite(held) else 0.0, dist if np.isfinite(dist) else math.inf)

    present = [p for p in controllers if any(r["policy"] == p for r in rows)]
    return min(present, key=key) if present else None


def oracle_section(
    rows: list[dict[str, Any]],
    conditions: list[Condition],
    names: list[str],
    controllers: list[str],
    oracles: list[str],
    seeds: list[int],
) -> list[str]:
    """Per condition with oracles: the best controller per object against Oracle-J and Oracle-pose.

    On the oracles' tasks only (``seeds``), so that every number of a row comes from the same tasks.
    """
    parts: list[str] = []
    for cond in conditions:
        sel = [r for r in rows if r["condition"] == cond.name and r["seed"] in seeds]
        present = [o for o in oracles if any(r["policy"] == o for r in sel)]
        if not cond.oracles or not present:
            continue
        parts += [f"### {cond.name} ({cond.description})", ""]
        table = []
        for name in names + ["all"]:
            obj_rows = sel if name == "all" else [r for r in sel if r["object"] == name]
            best = _best_controller(obj_rows, controllers)
            cells = []
            for p in ([best] if best else []) + present:
                g = [r for r in obj_rows if r["policy"] == p]
                held = reporting.column_stats([r.get("held") for r in g]).mean
                dist = reporting.column_stats([r.get("final_contour_distance") for r in g]).median
                cells.append(f"{held:.0%}, {dist:.1f}")
            if best:
                cells[0] = f"{best}: {cells[0]}"
            else:
                cells.insert(0, "—")
            table.append([name, *cells])
        head = [f"{o}{reporting.ORACLE_MARK}: held, median dist." for o in present]
        parts += [md_table(["object", "best controller: held, median dist. (px)", *head], table), ""]
        summary = []
        for p in present:
            g = [r for r in sel if r["policy"] == p]
            rate = reporting.column_stats([r["held"] for r in g]).mean
            summary.append(f"{p}{reporting.ORACLE_MARK} holds {rate:.0%}")
        ctrl = {
            p: reporting.column_stats([r["held"] for r in sel if r["policy"] == p]).mean
            for p in controllers
            if any(r["policy"] == p for r in sel)
        }
        if ctrl:
            lo, hi = min(ctrl, key=ctrl.get), max(ctrl, key=ctrl.get)
            summary.insert(
                0,
                f"the controllers hold {ctrl[lo]:.0%} ({lo}) to {ctrl[hi]:.0%} ({hi}) of the tasks"
                if ctrl[lo] != ctrl[hi]
                else f"every controller holds {ctrl[lo]:.0%} of the tasks",
            )
        parts += [f"Over all objects, {', '.join(summary)}.", ""]
        ends = {}
        for p in controllers + present:
            g = [r for r in sel if r["policy"] == p]
            if g:
                ends[p] = (
                    reporting.column_stats([r["final_error"] for r in g]).median,
                    reporting.column_stats([r["final_contour_distance"] for r in g]).median,
                )
        if any(p in ends for p in controllers) and "Oracle-J" in ends:
            ce = [ends[p] for p in controllers if p in ends]
            parts += [
                f"Median final ||e1|| (contour distance): Oracle-J{reporting.ORACLE_MARK} {ends['Oracle-J'][0]:.4f} "
                f"({ends['Oracle-J'][1]:.1f} px); the controllers {min(e for e, _ in ce):.4f}-"
                f"{max(e for e, _ in ce):.4f} ({min(d for _, d in ce):.1f}-{max(d for _, d in ce):.1f} px). "
                + hold_band_sentence(sel, controllers),
                "",
            ]
    return parts


def hold_band_sentence(rows: list[dict[str, Any]], controllers: list[str], oracle: str = "Oracle-J") -> str:
    """Where the median final ``||e1||`` (in units of each episode's tolerance) lies against the hold band.

    Which controllers end inside their hold band (:data:`~baselines.controllers.base.HOLD_FRACTION` x the
    tolerance, below which a controller holds still; its lead and stall rule also stop it a little above, inside
    the release band) and whether ``oracle`` ends below every controller: stated
    from ``rows``, whatever they show. "" when ``rows`` have no controller or no ``oracle`` episode.
    """

    def median(p: str) -> float:
        return reporting.column_stats(
            [r["final_error"] / r["tolerance"] for r in rows if r["policy"] == p and r.get("final_error") is not None]
        ).median

    rel = {p: median(p) for p in controllers if any(r["policy"] == p for r in rows)}
    rel = {p: v for p, v in rel.items() if np.isfinite(v)}
    ref = median(oracle) if any(r["policy"] == oracle for r in rows) else math.nan
    if not rel or not np.isfinite(ref):
        return ""
    lo, hi = min(rel.values()), max(rel.values())
    inside = [p for p, v in rel.items() if v <= HOLD_FRACTION]
    span = f"{lo:.2f} x" if lo == hi else f"{lo:.2f}-{hi:.2f} x"
    if len(inside) == len(rel):
        which = "every one inside its hold band"
    elif not inside:
        which = "none inside its hold band"
    else:
        which = f"{len(inside)} of {len(rel)} ({', '.join(inside)}) inside their hold band"
    side = "ends below every controller" if ref < lo else "does not end below every controller"
    return (
        f"Relative to the success tolerance the controllers end at {span} (median final ||e1||), {which} "
        f"({HOLD_FRACTION:g} x); {oracle}{reporting.ORACLE_MARK} {side}: {ref:.2f} x."
    )


#: The median bound (px) of the precision target, also read by :func:`band_precision_sentence`.
_PRECISION_BOUND = 3.0
#: Issue #11's targets on the reporting tasks: (condition, policies, column, statistic, bound, kind, text, limit).
#: ``limit``: the oracles that bound the target, the first one that ran on the condition is reported beside it
#: (FTSMC's targets: its own law on the true Jacobian; the others: Oracle-J).
_FTSMC_LIMIT = ("Oracle-FTSMC", "Oracle-J")
TARGETS = (
    ("default", ("FTSMC",), "held", "mean", 0.95, ">=", "FTSMC holds >= 95% of the tasks of every object",
     _FTSMC_LIMIT),
    ("default", None, "held", "mean", 0.85, ">=", "every controller holds >= 85% of the tasks of every object",
     ("Oracle-J",)),
    (
        "default",
        None,
        "saturation_share",
        "median",
        0.05,
        "<=",
        "<= 5% saturated steps after the first reach (median over episodes), every controller and object",
        ("Oracle-J",),
    ),
    (
        "reflection",
        None,
        "final_contour_distance",
        "median",
        _PRECISION_BOUND,
        "<=",
        "reflection-aware features: final contour distance median <= 3 px, every controller and object",
        ("Oracle-J",),
    ),
    (
        "reflection",
        None,
        "final_contour_distance",
        "p90",
        6.0,
        "<=",
        "reflection-aware features: final contour distance p90 <= 6 px, every controller and object",
        ("Oracle-J",),
    ),
    ("hard", ("FTSMC",), "held", "mean", 0.85, ">=", "hard goals: FTSMC holds >= 85% of the tasks of every object",
     _FTSMC_LIMIT),
)  # fmt: skip


def _target_cells(rows, names, cond, pols, col, stat) -> list[tuple[float, str, str]]:
    """``(value, object, policy)`` of one target's statistic per (object, policy) with a finite value."""
    cells = []
    for name in names:
        for p in pols:
            g = [r[col] for r in rows if r["condition"] == cond and r["object"] == name and r["policy"] == p]
            value = getattr(reporting.column_stats(g), stat)
            if g and np.isfinite(value):
                cells.append((value, name, p))
    return cells


def _limit_oracle(rows, names, cond, limit, col, stat) -> tuple[str | None, list[tuple[float, str, str]]]:
    """The first oracle of a target's ``limit`` with a cell on condition ``cond``, and its cells.

    ``(None, [])`` when none of them ran.
    """
    for oracle in limit:
        cells = _target_cells(rows, names, cond, (oracle,), col, stat)
        if cells:
            return oracle, cells
    return None, []


def _target_verdict(cells: list[tuple[float, str, str]], bound: float, kind: str) -> tuple[list[bool], tuple]:
    """Which cells meet ``value >= bound`` (``kind`` ">=") or ``value <= bound``, and the worst cell."""
    ok = [(v >= bound) if kind == ">=" else (v <= bound) for v, _, _ in cells]
    return ok, (min(cells) if kind == ">=" else max(cells))


def band_precision_sentence(rows: list[dict[str, Any]], names: list[str]) -> str:
    """What the hold band costs in precision, read off the two oracles on the same tasks of the default goals.

    Oracle-FTSMC runs FTSMC's hold band, stall rule and lead on the true Jacobian; Oracle-J servos on without a
    band. Their median final contour distance per object, and on how many objects each is at most 3 px (the
    precision targets' median bound), stated from ``rows`` whatever they show. "" unless both oracles ran there.
    """
    band = _target_cells(rows, names, "default", ("Oracle-FTSMC",), "final_contour_distance", "median")
    free = _target_cells(rows, names, "default", ("Oracle-J",), "final_contour_distance", "median")
    if not band or not free:
        return ""
    mark = reporting.ORACLE_MARK
    n_band, n_free = (sum(_target_verdict(cells, _PRECISION_BOUND, "<=")[0]) for cells in (band, free))

    def span(cells: list[tuple[float, str, str]], meet: int) -> str:
        lo, hi = min(v for v, _, _ in cells), max(v for v, _, _ in cells)
        return f"{lo:.1f}-{hi:.1f} px, at most {_PRECISION_BOUND:g} px on {meet} of {len(cells)} objects"

    reading = (
        "so a law that stops at the hold band ends farther from the goal even on the true Jacobian, and the "
        "controllers' misses of the precision targets are partly the price of the band that their estimates need "
        "in order to hold"
        if n_band < n_free
        else "so on these tasks the band does not cost the oracle its precision"
    )
    return (
        f"The hold band and the precision targets: on the default goals (the paper's features; Oracle-FTSMC{mark} "
        f"does not run with the reflection-aware ones) Oracle-FTSMC{mark}, FTSMC's hold band on the true Jacobian, "
        f"ends at a median final contour distance per object of {span(band, n_band)}; Oracle-J{mark}, which servos "
        f"on below any band, {span(free, n_free)}; {reading} "
        "(`docs/design_notes.md`, \"The precision targets and the hold band\")."
    )


def targets_section(rows: list[dict[str, Any]], names: list[str], controllers: list[str]) -> list[str]:
    """Each target of :data:`TARGETS`: met or not, the worst (object, policy) cell and how many cells meet it.

    Beside it, the same criterion for the target's limit oracle on the same condition's tasks where it ran (one
    cell per object): where the oracle also misses an object, the target lies beyond what the law reaches there
    on the true Jacobian; where it meets it and a controller does not, the gap is the controller's estimate.
    """
    table, used = [], []
    for cond, pols, col, stat, bound, kind, text, limit in TARGETS:
        cells = _target_cells(rows, names, cond, pols or controllers, col, stat)
        if not cells:
            continue
        fmt = "{:.0%}" if col in ("held", "saturation_share") else "{:.1f} px"
        ok, worst = _target_verdict(cells, bound, kind)
        line = [text, "yes" if all(ok) else "**no**", f"{worst[2]} on {worst[1]}: {fmt.format(worst[0])}",
                f"{sum(ok)} of {len(ok)}"]  # fmt: skip
        oracle, ocells = _limit_oracle(rows, names, cond, limit, col, stat)
        if oracle is not None:
            used.append(oracle)
            ook, oworst = _target_verdict(ocells, bound, kind)
            missed = [name for (_, name, _), good in zip(ocells, ook, strict=True) if not good]
            line.append(
                f"{oracle}{reporting.ORACLE_MARK}: {sum(ook)} of {len(ook)} objects"
                + (f"; misses {', '.join(missed)} (worst {fmt.format(oworst[0])})" if missed else "")
            )
        else:
            line.append("—")
        table.append(line)
    head = ["target", "met", "worst cell", "cells meeting it"]
    note = []
    if used:
        head.append("limit: an oracle on the same tasks")
        mark = reporting.ORACLE_MARK
        note = [
            "The last column applies the same criterion to an oracle on the same tasks, one cell per object: for "
            f"FTSMC's targets Oracle-FTSMC{mark} (FTSMC's own law, hold band and output stage on the simulator's "
            f"quasi-static Jacobian, refreshed every 30 steps of the law), for the others Oracle-J{mark} (the "
            "visual-servoing law on it). Where the oracle misses an object too, a perfect Jacobian estimate would "
            "not meet the target there with that law and these features: a limit, not a gap. Where it meets it and "
            f"a controller does not, the gap is the controller's estimate. Oracle-pose{mark} (the goal's gripper "
            "poses) shows what the task itself allows.",
            "",
        ]
        band = band_precision_sentence(rows, names)
        if band:
            note += [band, ""]
    else:
        table = [line[:-1] for line in table]
    return [
        "## Targets (issue #11)",
        "",
        "Measured on the reporting tasks above; a cell is one (object, policy).",
        "",
        md_table(head, table),
        "",
        *note,
    ]


def _held_counts(rows, cond: str, name: str, policy: str) -> tuple[int, int]:
    """Held tasks and tasks of one (condition, object, policy) cell."""
    g = [r["held"] for r in rows if r["condition"] == cond and r["object"] == name and r["policy"] == policy]
    return sum(bool(v) for v in g), len(g)


def held_misses_section(
    rows: list[dict[str, Any]], names: list[str], controllers: list[str], heading: bool = True
) -> list[str]:
    """Every cell that misses a held-rate target of :data:`TARGETS`, with its uncertainty and its oracle's.

    Per missed (object, policy) cell: the held rate with its 95% Wilson interval over the cell's tasks
    (:func:`baselines.statistics.wilson_interval`), the target's limit oracle on the same tasks, and the paired
    difference controller - oracle of ``held`` with its bootstrap 95% CI
    (:func:`baselines.statistics.compare_policies`). The reading: *limit* where the oracle misses the target on
    that object as well; otherwise *gap resolved* where the difference's CI lies below 0, *cannot separate* where
    it contains 0. Empty if no cell misses. ``heading=False`` leaves out the heading and the paragraph that
    explains the columns (:mod:`baselines.held_misses` prints its own).
    """
    table, readings, resolved_rates = [], [], 0
    for cond, pols, col, stat, bound, kind, text, limit in TARGETS:
        if col != "held" or kind != ">=":
            continue
        cells = _target_cells(rows, names, cond, pols or controllers, col, stat)
        oracle, _ = _limit_oracle(rows, names, cond, limit, col, stat)
        for value, name, policy in cells:
            if value >= bound:
                continue
            k, n = _held_counts(rows, cond, name, policy)
            low, high = statistics.wilson_interval(k, n)
            resolved_rates += high < bound
            line = [text, name, policy, f"{k}/{n} = {value:.0%} [{low:.1%}, {high:.1%}]"
                    + (" (miss resolved)" if high < bound else "")]  # fmt: skip
            if oracle is None:
                line += ["—", "—", "no oracle ran"]
            else:
                ok, on = _held_counts(rows, cond, name, oracle)
                d = statistics.compare_policies(rows, policy, oracle, "held", condition=cond, object=name)
                if on and ok / on < bound:
                    reading = "limit"
                elif d.below:
                    reading = "gap resolved"
                else:
                    reading = "cannot separate"
                line += [f"{oracle}{reporting.ORACLE_MARK}: {ok}/{on}", d.text("{:+.0%}"), reading]
            readings.append(line[-1])
            table.append(line)
    if not table:
        return []
    # each reading, counted: (reading, one, several)
    words = (("limit", "limit", "limits"), ("gap resolved", "resolved gap", "resolved gaps"),
             ("cannot separate", "not separable from its oracle", "not separable from their oracle"),
             ("no oracle ran", "without an oracle", "without an oracle"))  # fmt: skip
    counted = [(readings.count(w), one, several) for w, one, several in words if w in readings]
    counts = ", ".join(f"{k} {one if k == 1 else several}" for k, one, several in counted)
    summary = [
        md_table(["target", "object", "policy", "held [95% CI]", "limit oracle, same tasks",
                  "controller - oracle [95% CI]", "reading"], table),  # fmt: skip
        "",
        f"{len(table)} missed cells: {counts}. {resolved_rates} of the {len(table)} rates "
        f"{'lies' if resolved_rates == 1 else 'lie'} wholly below the target, 95% interval included.",
        "",
    ]
    if not heading:
        return summary
    return [
        "### The held-rate misses and their uncertainty",
        "",
        "Each cell above that misses a held-rate target: its held rate with the 95% Wilson interval over its tasks "
        "(`baselines.statistics.wilson_interval`; *miss resolved*: the whole interval lies below the target), the "
        "target's limit oracle on the same tasks, and the paired difference controller - oracle of the held rate "
        "(bootstrap 95% CI over the tasks, 10,000 resamples, seed 0). Reading: *limit*, the oracle misses the target "
        "on that object too; *gap resolved*, the oracle meets it and the controller holds fewer of the same tasks "
        "(the CI lies below 0); *cannot separate*, the oracle meets it but these tasks do not tell the controller "
        "from it.",
        "",
        *summary,
    ]


def mirror_section(rows: list[dict[str, Any]], names: list[str], controllers: list[str]) -> list[str]:
    """Mirror-end rates per object and controller for both feature variants (default goals), paired CIs."""
    sel = [r for r in rows if r["difficulty"] == "default" and r["policy"] in controllers]
    variants = [f for f in FEATURE_SETS if any(r["features"] == f for r in sel)]
    if not variants:
        return []
    parts = [
        "A final contour is a *mirror end* when its distance to the goal's mirror image "
        f"(`shapeservo_gym.features.mirror_contour`) is below {metrics.MIRROR_RATIO:g} times its distance to the "
        f"goal and the latter is at least {metrics.MIRROR_MIN_PX:g} px: the policy converged to the twin shape "
        "that the paper's features cannot tell from the goal. Default goals; cells: mirror-end rate (count).",
        "",
    ]
    table = []
    for name in names + ["all"]:
        cells = []
        for v in variants:
            for p in controllers:
                g = [
                    r for r in sel if r["features"] == v and r["policy"] == p and (name == "all" or r["object"] == name)
                ]
                cells.append(reporting.rate_cell(g, "mirror_end"))
        table.append([name, *cells])
    parts += [md_table(["object", *(f"{p} ({v})" for v in variants for p in controllers)], table), ""]
    if len(variants) == 2:
        a_v, b_v = variants[1], variants[0]
        parts += [
            f"Paired over the same tasks (object, seed), {a_v} - {b_v}, mean [95% CI] (pairs):",
            "",
        ]
        table = []
        for p in controllers:
            cells = []
            for m, fmt in (("mirror_end", "{:+.0%}"), ("held", "{:+.0%}"), ("final_contour_distance", "{:+.2f}")):
                vals = {}
                for v in (a_v, b_v):
                    vals[v] = {
                        (r["env_id"], r["seed"]): r.get(m) for r in sel if r["features"] == v and r["policy"] == p
                    }
                common = sorted(set(vals[a_v]) & set(vals[b_v]))
                d = statistics.paired_difference([vals[a_v][t] for t in common], [vals[b_v][t] for t in common])
                cells.append(d.text(fmt))
            table.append([p, *cells])
        header = ["controller", "mirror-end rate", "held rate", "final contour distance (px)"]
        parts += [md_table(header, table), ""]
    return parts


def seed_range(seeds: list[int]) -> str:
    """The seeds of a run as text: ``"1000"`` for one, ``"1000-1009"`` (first-last) for more."""
    return f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"


def timing_table(meta: dict[str, Any]) -> str:
    """Per condition and policy: episodes, median wall and CPU seconds per episode, total CPU."""
    return md_table(
        ["condition", "policy", "episodes", "median wall / episode (s)", "median CPU / episode (s)", "total CPU (s)"],
        [
            [cond, p, t["episodes"], f"{t['median_wall_s']:.2f}", f"{t['median_cpu_s']:.2f}", f"{t['total_cpu_s']:.0f}"]
            for cond, per in meta["timing"].items()
            for p, t in per.items()
        ],
    )


def _report_header(path: Path, out: Path, controllers, oracles, conditions, meta) -> list[str]:
    """Title, command, machine, seeds and the conditions table of the report."""
    seeds = meta["seeds"]
    command = meta.get("command") or f"python scripts/evaluate.py --seeds {meta['n_seeds']} --out {out} --report {path}"
    parts = [
        "# Results: reference controllers and oracles on the six objects",
        "",
        generated_by(command, meta),
        "",
        f"**Seeds.** Every number here comes from the reporting seeds {seed_range(seeds)} ({len(seeds)} "
        f"task{'s' if len(seeds) > 1 else ''} per "
        "object and condition; every policy of a condition runs on the same tasks). The defaults of the "
        f"controllers and of the protocol were chosen on the tuning seeds {meta['tuning_seed_base']} and up "
        "(`baselines.evaluation.tuning_seeds`) only, never on a reporting task.",
        "",
        "**Protocol.** Episodes run the full horizon (`terminate_on_success=False`). Conditions:",
        "",
    ]
    table = []
    for c in conditions:
        pols = ", ".join(controllers + [f"{o}{reporting.ORACLE_MARK}" for o in c.oracle_list(oracles)])
        jac = (
            f"every {meta['oracle_every']} steps, seeds {seed_range(meta.get('jacobian_seeds', meta['oracle_seeds']))}"
            if c.jacobian_error and meta["oracle_every"]
            else "—"
        )
        table.append([c.name, f"`{c.difficulty}`", f"`{c.features}`", pols, jac])
    parts.append(md_table(["condition", "goal difficulty", "features", "policies", "Jacobian error"], table))
    if oracles and any(c.oracles for c in conditions):
        opts = "; ".join(
            f"{o}: {', '.join(f'{k}={v}' for k, v in kw.items())}" for o, kw in meta["oracle_kwargs"].items() if kw
        )
        parts += [
            "",
            f"The oracles run on the first {len(meta['oracle_seeds'])} reporting seeds of each object "
            f"({seed_range(meta['oracle_seeds'])}, the controllers' tasks)"
            + (f"; options {opts}" if opts else "")
            + ".",
        ]
    if meta.get("object_defaults"):
        per_object = "; ".join(
            f"{o}: {', '.join(f'`{k}={v}`' for k, v in kw.items())}" for o, kw in meta["object_defaults"].items()
        )
        parts += [
            "",
            "The controllers are built by `from_env(env)`: the generic defaults and, per object, the exploration "
            f"options of `baselines.controllers.object_defaults` ({per_object}), chosen on the tuning seeds as well.",
        ]
    if meta.get("max_steps"):
        parts += ["", f"**Episodes cut at {meta['max_steps']} steps** (a smoke run): held, t_s and IAE mean little."]
    return parts


def write_report(path: Path, out: Path, objects, controllers, oracles, conditions, rows, stats, tables, meta) -> None:
    """``results.md``: seeds and protocol, the held rates, the claims, the oracles, mirror ends, the tables."""
    rel = os.path.relpath(out, path.parent)
    names = [object_name(e) for e in objects]
    tol = sorted({r.get("tolerance") for r in rows if r.get("tolerance") is not None})
    parts = _report_header(path, out, controllers, oracles, conditions, meta)
    parts += [
        "",
        "**Words** (`shapeservo_gym.metrics`, one definition each; tolerance "
        + (", ".join(f"{t:g}" for t in tol) if tol else "the env's `success_tolerance`")
        + " on ||e1||): *held* = inside the tolerance at the last step and on at least "
        f"{metrics.HOLD_FRACTION:.0%} of the steps of the last {metrics.HOLD_WINDOW_S:g} s, without a failure (the "
        "headline); *reached* = inside at some step; *last entry* = time of the last step at which ||e1|| enters "
        "the tolerance; *saturated after reach* = share of the steps after the first reach with a velocity component "
        f"at >= {metrics.SATURATION_LEVEL:.1%} of its limit; *contour dist.* = final mean symmetric nearest-point "
        "distance to the goal contour (px); *mirror end*: see below. Then the paper's indices T_max, t_d, t_s, IAE "
        "(Fig. 13/17) and the Jacobian error (median over the episode of ||J_hat - J||_F / ||J||_F against the "
        'quasi-static oracle `deformation_jacobian(method="quasi_static")`). '
        f"{reporting.ORACLE_MARK} marks an oracle: it reads the simulator, is listed after the controllers and is "
        "left out of every ranking and verdict.",
        "",
    ]
    parts += targets_section(rows, names, controllers)
    parts += held_misses_section(rows, names, controllers)
    parts += ["## Held rate", ""]
    for c in conditions:
        sel = [r for r in rows if r["condition"] == c.name]
        pols = controllers + c.oracle_list(oracles)
        parts += [
            f"### {c.name} ({c.description})",
            "",
            held_overview(sel, names, pols),
            "",
            f"![held and final contour distance]({rel}/held_{c.name}.png)",
            "",
        ]
    parts += [
        "## The paper's claims",
        "",
        "Verdicts from paired bootstrap 95% confidence intervals over the tasks "
        "(`baselines.statistics`, 10,000 resamples, seed 0), controllers only; t_d and t_s are paired over the "
        "tasks where both policies have them. Rules:",
        "",
    ]
    parts += [f"- *{k}*: {v}" for k, v in statistics.CLAIM_RULES.items()]
    parts.append("")
    for difficulty in dict.fromkeys(c.difficulty for c in conditions if c.features == "moments"):
        parts += claims_section(rows, difficulty, controllers)
    if any(c.oracles for c in conditions) and oracles:
        parts += [
            "## Oracles",
            "",
            "Privileged upper bounds, not controllers (`baselines.controllers.oracles`): *Oracle-J* servos on the "
            "simulator's true quasi-static Jacobian, *Oracle-FTSMC* runs FTSMC's own law, hold band and output "
            "stage on it (no estimator), *Oracle-pose* drives the grippers straight to the goal's gripper poses. "
            "The gap of a controller to Oracle-J (of FTSMC to Oracle-FTSMC) is what its estimator loses; the gap "
            "of those to Oracle-pose is the limit of the law and the features (shapes they cannot tell apart, local "
            "minima of ||e1||). Best controller: highest held rate, ties by the lower median final contour distance. "
            f"On the oracles' tasks only (seeds {seed_range(meta['oracle_seeds'])}).",
            "",
        ]
        parts += oracle_section(rows, conditions, names, controllers, oracles, meta["oracle_seeds"])
    mirror = mirror_section(rows, names, controllers)
    if mirror:
        parts += ["## Mirror ends: the paper's features against the reflection-aware ones", ""] + mirror
        for c in conditions:
            if c.difficulty == "default":
                parts += [f"![final contours, {c.name}]({rel}/final_contours_{c.name}.png)", ""]
    parts += [
        "## Per object",
        "",
        "Each cell: rate (count when not every episode has a value), median or p90 over "
        "the episodes, or mean ± std over the episodes that have the value (count when not all).",
        "",
    ]
    for env_id, name in zip(objects, names):
        parts += [f"### {name}", ""]
        for c in conditions:
            parts += [f"{c.name} ({c.description}):", "", tables[c.name][env_id], ""]
        parts += [f"![errors]({rel}/errors_{name}.png)", "", f"![contours]({rel}/contours_{name}.png)", ""]
    others = [c for c in conditions if c.difficulty != "default"]
    if others:
        parts += ["## Final contours, other conditions", ""]
        parts += [f"![final contours, {c.name}]({rel}/final_contours_{c.name}.png)" for c in others] + [""]
    parts += [
        "## Time",
        "",
        f"{run_line(meta)}. "
        + (
            f"Each of the {meta['tasks']} tasks (condition, object, seed) was drawn once, "
            f"{meta['task_draw_s']:.0f} s of the workers' time in all; every policy's reset then restored it from "
            "the env's task cache (`shapeservo_gym.envs.task_cache`, bit for bit the drawn task). "
            if "tasks" in meta
            else ""
        )
        + "Per episode (one worker; the reset, the episode and its metrics):",
        "",
        timing_table(meta),
        "",
        "## Feature profiles",
        "",
        f"![features]({rel}/feature_profiles.png)",
        "",
    ]
    path.write_text("\n".join(parts))

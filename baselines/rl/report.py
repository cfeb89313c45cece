"""Score trained agents beside the reference controllers and write the RL report (``docs/rl.md``).

Every trained run found under the runs folder (its ``final_model.zip``: the model after its whole budget,
never one picked on the task seeds) and every reference controller is scored through
:func:`baselines.evaluation.run_episode` on the *default* env of each object and the same task seeds
(:func:`baselines.evaluation.task_seeds`), so the table columns are the controllers' (held first, then
reached, contour distance, T_max, t_d, t_s, IAE, ...), and the verdict compares held rates. An agent's cell
is the mean ± std over all (training seed, task seed) episodes. Learning curves come from the runs'
``eval.csv``: per training seed the mean over the task seeds, then mean ± std over training seeds.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from baselines import reporting
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode, task_seeds
from baselines.jobs import map_jobs
from baselines.markdown import md_table
from baselines.rl.agent import DISPLAY_NAMES, load_agent
from baselines.rl.envs import object_name
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.layout import RunLayout, find_runs
from baselines.rl.training import machine
from shapeservo_gym import MAX_EPISODE_STEPS
from shapeservo_gym.validation import check_bool, check_choice, check_int

#: The reference controllers, in the paper's order.
REFERENCE_CONTROLLERS = ("FTSMC", "LSMC", "RLS", "LKF")


def _controllers() -> dict[str, Any]:
    """``baselines.controllers.CONTROLLERS``, imported only when controllers are asked for."""
    from baselines.controllers import CONTROLLERS

    return CONTROLLERS


def _steps_text(steps: int) -> str:
    return f"{steps // 1_000_000}M" if steps % 1_000_000 == 0 else f"{steps / 1000:g}k"


def agent_label(config: dict[str, Any], budgets: dict[str, set[int]] | None = None) -> str:
    """The name of a run's policy in the tables: its algorithm's (``"SAC+HER"``), and when ``budgets`` (algorithm ->
    the budgets of the report's runs of it) holds several budgets for that algorithm, the run's own as well
    (``"SAC+HER 200k"``, ``"SAC+HER 1M"``), so that runs of one algorithm with different budgets are reported
    side by side.
    """
    name = DISPLAY_NAMES[config["algo"]]
    if budgets is not None and len(budgets.get(config["algo"], ())) > 1:
        return f"{name} {_steps_text(int(config['steps']))}"
    return name


def _score_job(job: tuple) -> dict[str, Any]:
    """One episode: ``("agent", run_folder, env_id, seed, max_steps[, label])`` or ``("controller", name, ...)``."""
    kind, what, env_id, seed, max_steps = job[:5]
    env = gym.make(env_id, **EVAL_ENV_KWARGS)
    try:
        if kind == "agent":
            policy = load_agent(what, env_id)
            config = json.loads(RunLayout(Path(what)).config.read_text())
            name = job[5] if len(job) > 5 else agent_label(config)
            extra = {"train_seed": config["seed"], "algo": config["algo"]}
        else:
            policy = _controllers()[what].from_env(env)
            name, extra = what, {}
        t0 = time.perf_counter()
        record = run_episode(env, policy, seed, policy_name=name, max_steps=max_steps)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    row = record.summary()
    row.update(extra, wall_s=wall, kind=kind)
    return {"row": row, "curves": record.curves()}


def _eval_t_max(row: dict[str, str]) -> float:
    """``T_max`` of one ``eval.csv`` row: its column, or for rows logged before it (whose episodes ended at the
    first success) the episode length; :data:`shapeservo_gym.MAX_EPISODE_STEPS` when the tolerance was never
    reached.
    """
    if not int(row["success"]):
        return float(MAX_EPISODE_STEPS)
    return float(row.get("T_max") or row["steps"])


def read_eval_csv(path: Path) -> dict[int, dict[str, float]]:
    """``eval.csv`` -> timestep -> mean over task seeds of ``success``, ``held``, ``final_error`` and ``T_max``.

    The training-time evaluation runs the training env. ``T_max`` (steps to the tolerance) is the logged one,
    or, in a run logged before that column (its episodes ended at the first success), the episode length; an
    episode that never reached the tolerance counts the full episode, :data:`shapeservo_gym.MAX_EPISODE_STEPS`.
    ``held`` is NaN for such older runs.
    """
    groups: dict[int, list[dict[str, str]]] = defaultdict(list)
    with Path(path).open(newline="") as fh:
        for row in csv.DictReader(fh):
            groups[int(row["timesteps"])].append(row)
    return {
        t: {
            "success": float(np.mean([float(r["success"]) for r in rows])),
            "held": float(np.mean([float(r["held"]) if r.get("held") else np.nan for r in rows])),
            "final_error": float(np.mean([float(r["final_error"]) for r in rows])),
            "T_max": float(np.mean([_eval_t_max(r) for r in rows])),
        }
        for t, rows in sorted(groups.items())
    }


def learning_curve(runs: list[dict[int, dict[str, float]]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std over runs of ``key`` on a common timestep grid (linear between evaluations)."""
    runs = [r for r in runs if r]
    if not runs:
        return np.empty(0), np.empty(0), np.empty(0)
    end = min(max(r) for r in runs)
    grid = np.array(sorted({t for r in runs for t in r if t <= end}), dtype=float)
    values = np.array([np.interp(grid, list(r), [v[key] for v in r.values()]) for r in runs])
    return grid, values.mean(axis=0), values.std(axis=0)


def plot_learning_curves(
    env_id: str,
    curves: dict[str, list[dict[int, dict[str, float]]]],
    path: Path,
    reference: dict[str, float] | None = None,
    tolerance: float | None = None,
) -> None:
    """Success rate and mean ``T_max`` against env steps, one line per algorithm (mean ± std over training
    seeds); ``reference`` holds the controllers' mean ``T_max`` on the scoring tasks (dashed lines).

    Both quantities mean the same in the training-time evaluation (episodes ending at the first success, or
    full-length ones for a run trained with ``terminate_on_success=False``) as in the table (full-length
    episodes): whether and when ``||e1||`` first reaches the tolerance. Runs whose evaluation logged *held*
    and ran full-length episodes also get their held rate, dotted.
    """
    fig, (ax0, ax1) = reporting.subplots(1, 2, figsize=(11, 4))
    for label, runs in curves.items():
        color = reporting.POLICY_COLORS.get(label)
        for ax, key in ((ax0, "success"), (ax1, "T_max")):
            grid, mean, std = learning_curve(runs, key)
            if not len(grid):
                continue
            (line,) = ax.plot(grid, mean, color=color,
                              label=f"{label} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.2)
            color = line.get_color()
        grid, mean, _ = learning_curve(runs, "held")
        if len(grid) and np.isfinite(mean).all():
            ax0.plot(grid, mean, ls=":", color=color, label=f"{label}: held")
    for name, value in (reference or {}).items():
        ax1.axhline(value, ls="--", lw=0.9, color=reporting.POLICY_COLORS.get(name), label=name)
    ax0.set_ylim(-0.05, 1.05)
    ax0.set_ylabel("success rate on the task seeds")
    ax1.set_ylim(0, MAX_EPISODE_STEPS * 1.05)
    ax1.set_ylabel(
        f"mean T_max (steps to ||e1|| <= {tolerance:g}; {MAX_EPISODE_STEPS}: never)"
        if tolerance is not None
        else "mean T_max (steps)"
    )
    for ax in (ax0, ax1):
        ax.set_xlabel("env steps")
        ax.legend(fontsize=8)
    fig.suptitle(f"{env_id}: learning curves (mean ± std over training seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _load_runs(roots: list[Path], objects: list[str] | None, algos: list[str] | None) -> list[dict[str, Any]]:
    found = []
    for layout in (layout for root in roots for layout in find_runs(root)):
        config = json.loads(layout.config.read_text())
        if objects and object_name(config["env_id"]) not in objects:
            continue
        if algos and config["algo"] not in algos:
            continue
        if not layout.final_model.exists():
            print(f"skipping {layout.root}: no final_model.zip (unfinished; continue it with --resume)")
            continue
        info = json.loads(layout.train_info.read_text()) if layout.train_info.exists() else {}
        found.append({"layout": layout, "config": config, "train": info})
    return found


def run_report(
    runs_root: Path | list[Path],
    out: Path,
    report: Path | None = None,
    *,
    n_seeds: int = 10,
    controllers: list[str] | None = None,
    objects: list[str] | None = None,
    algos: list[str] | None = None,
    max_steps: int | None = None,
    workers: int = 1,
    progress: bool = True,
    command: str | None = None,
    demos: Path | str | None = None,
) -> dict[str, Any]:
    """Score the runs under ``runs_root`` and the ``controllers``; write ``out/`` and the Markdown ``report``.

    ``runs_root`` is one folder or a list of them (e.g. a study and its longer runs); a run's policy is named
    by :func:`agent_label`.

    ``controllers=None`` means all four reference controllers; ``[]`` none. ``max_steps`` caps every episode
    (for quick checks only: the report says so). ``command`` is quoted in the report. ``workers``: processes
    for the episodes (0 or 1: this one). ``demos``: the ``summary.json`` that ``shapeservo bc`` writes beside
    its report (``docs/bc/summary.json``); when given and present, the report quotes its behaviour-cloning and
    demonstration-seeded results in a section of their own (:func:`demos_lines`), scored by that command.
    Returns ``{"rows", "stats", "wall_s", "runs"}``.

    Raises:
        TypeError: if an argument has the wrong type (a name that is not a str, a bool or a float for a count).
        ValueError: if a name is unknown or a count out of range.
        FileNotFoundError: if there is no finished run under ``runs_root``.
    """
    for algo in algos or []:
        check_choice(algo, "algos", ALGO_NAMES)
    seeds = task_seeds(check_int(n_seeds, "n_seeds", low=1))
    workers = check_int(workers, "workers", low=0)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    progress = check_bool(progress, "progress")
    roots = [Path(runs_root)] if isinstance(runs_root, (str, Path)) else [Path(r) for r in runs_root]
    runs = _load_runs(roots, objects, algos)
    if not runs:
        where = " or ".join(str(r) for r in roots)
        raise FileNotFoundError(f"no finished runs under {where}: train some with scripts/train.py first")
    controllers = list(REFERENCE_CONTROLLERS) if controllers is None else list(controllers)
    for name in controllers:
        check_choice(name, "controllers", _controllers())
    env_ids = sorted({r["config"]["env_id"] for r in runs}, key=lambda e: object_name(e))
    jobs = [
        ("controller", name, env_id, seed, max_steps) for env_id in env_ids for name in controllers for seed in seeds
    ]
    budgets: dict[str, set[int]] = defaultdict(set)
    for r in runs:
        budgets[r["config"]["algo"]].add(int(r["config"]["steps"]))
    for r in runs:
        r["label"] = agent_label(r["config"], budgets)
    jobs += [
        ("agent", str(r["layout"].root), r["config"]["env_id"], seed, max_steps, r["label"])
        for r in runs
        for seed in seeds
    ]

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = _run_jobs(jobs, workers, progress)
    wall = time.perf_counter() - t0

    rows = [r["row"] for r in results]
    reporting.write_csv(rows, out / "metrics.csv")
    stats = reporting.aggregate(rows)
    labels = {r["label"]: (ALGO_NAMES.index(r["config"]["algo"]), r["config"]["steps"]) for r in runs}
    agent_names = sorted(labels, key=labels.get)  # by algorithm, then budget
    with agent_colors(agent_names, {r["label"]: r["config"]["algo"] for r in runs}):
        tables = {
            env_id: _object_outputs(env_id, runs, results, stats, controllers + agent_names, seeds[0], out)
            for env_id in env_ids
        }
    summaries = [_run_summary(r) for r in runs]
    meta = {
        "command": command
        or f"python scripts/rl_report.py --runs {' '.join(map(str, roots))} --out {out} --report {report}",
        "scoring_wall_s": wall,
        "workers": workers,
        "controllers": controllers,
        "n_seeds": n_seeds,
        "seeds": seeds,
        "max_steps": max_steps,
        "machine": machine(),
        "runs": summaries,
        "hyperparams": {r["config"]["algo"]: _key_hyperparams(r["config"]["hyperparams"]) for r in runs},
        "verdict": verdict_text(stats, env_ids, controllers, agent_names, summaries, results[0]["curves"]["tolerance"]),
    }
    if demos is not None and Path(demos).is_file():
        meta["demos"] = {"path": str(demos), "summary": json.loads(Path(demos).read_text())}
    reporting.write_run_json(meta, out)
    if report is not None:
        write_report(Path(report), out, env_ids, tables, meta)
    return {"rows": rows, "stats": stats, "wall_s": wall, "runs": meta["runs"]}


#: Colours of an algorithm's further budgets ("SAC+HER 1M" beside "SAC+HER 200k"), none of them a controller's.
EXTRA_AGENT_COLORS = ("darkmagenta", "black", "saddlebrown", "navy", "goldenrod", "teal")


def agent_colors(labels: list[str], algos: dict[str, str]):
    """Distinct colours for the agents' labels in :data:`baselines.reporting.POLICY_COLORS` while plotting.

    An algorithm's first label (``labels`` is ordered by algorithm, then budget) takes the algorithm's own
    colour (``SAC+HER``: olive), its further budgets the next of :data:`EXTRA_AGENT_COLORS`, so no agent
    shares a colour with a controller or with another agent.
    """
    added: dict[str, str] = {}
    extras = itertools.cycle(EXTRA_AGENT_COLORS)
    for label in labels:
        if label in reporting.POLICY_COLORS:
            continue
        base = reporting.POLICY_COLORS.get(DISPLAY_NAMES.get(algos.get(label, ""), ""))
        added[label] = base if base is not None and base not in added.values() else next(extras)
    return reporting.temporary_colors(added)


def render_report(out: Path, report: Path, demos: Path | str | None = None) -> None:
    """Write the Markdown ``report`` again from a finished run's ``out/run.json`` and ``out/table_*.md`` alone.

    Nothing is scored or plotted: the page of :func:`run_report`, from the numbers it saved. ``demos``: a
    ``summary.json`` of ``shapeservo bc`` (scored by that command, not here) to quote instead of the one saved in
    ``run.json``, if the file exists; ``run.json`` is then updated to quote it too.

    Raises:
        FileNotFoundError: if ``out/run.json`` or an object's table is missing.
    """
    out = Path(out)
    meta = json.loads((out / "run.json").read_text())
    if demos is not None and Path(demos).is_file():
        meta["demos"] = {"path": str(demos), "summary": json.loads(Path(demos).read_text())}
        reporting.write_run_json(meta, out)
    env_ids = sorted({r["env_id"] for r in meta["runs"]}, key=lambda e: object_name(e))
    tables = {}
    for env_id in env_ids:
        text = (out / f"table_{object_name(env_id)}.md").read_text()
        tables[env_id] = text.removeprefix(f"### {env_id}\n\n").removesuffix("\n")
    write_report(Path(report), out, env_ids, tables, meta)


def _run_jobs(jobs: list[tuple], workers: int, progress: bool) -> list[dict[str, Any]]:
    if workers > 1:
        return map_jobs(_score_job, jobs, workers=workers, progress=progress, desc="episodes")
    return [_score_job(job) for job in tqdm(jobs, desc="episodes", disable=not progress)]


def _object_outputs(
    env_id: str,
    runs: list[dict[str, Any]],
    results: list[dict[str, Any]],
    stats: dict,
    policies: list[str],
    first_seed: int,
    out: Path,
) -> str:
    """Write one object's table, learning curves and error curves (task ``first_seed``); return the table."""
    name = object_name(env_id)
    table = reporting.markdown_table(env_id, stats, policies)
    (out / f"table_{name}.md").write_text(f"### {env_id}\n\n{table}\n")
    curves: dict[str, list] = defaultdict(list)
    for r in runs:
        if r["config"]["env_id"] == env_id and r["layout"].eval_csv.exists():
            evals = read_eval_csv(r["layout"].eval_csv)
            if r["config"].get("env_kwargs", {}).get("terminate_on_success", True):  # held means nothing there
                evals = {t: {**v, "held": float("nan")} for t, v in evals.items()}
            curves[r["label"]].append(evals)
    ours = [res for res in results if res["row"]["env_id"] == env_id]
    reference = {
        row["policy"]: stats[(env_id, row["policy"])]["T_max"][0]
        for row in (res["row"] for res in ours)
        if row["kind"] == "controller"
    }
    tolerance = ours[0]["curves"]["tolerance"] if ours else None
    plot_learning_curves(env_id, dict(curves), out / f"learning_{name}.png", reference, tolerance)
    first: dict[str, dict] = {}
    for res in ours:  # for agents, the first training seed listed
        if res["row"]["seed"] == first_seed and res["row"]["policy"] not in first:
            first[res["row"]["policy"]] = res["curves"]
    reporting.plot_error_curves(env_id, first, out / f"errors_{name}.png")
    return table


def _run_summary(run: dict[str, Any]) -> dict[str, Any]:
    config, info = run["config"], run["train"]
    segments = info.get("segments", [])
    return {
        "path": str(run["layout"].root),
        "algo": config["algo"],
        "label": run["label"],  # set by run_report
        "env_id": config["env_id"],
        "seed": config["seed"],
        "budget": config["steps"],
        "timesteps": info.get("timesteps"),
        "wall_s": info.get("total_wall_s"),
        "env_steps_per_s": segments[-1]["env_steps_per_s"] if segments else None,
        "n_envs": config["hyperparams"]["n_envs"],
        "env_kwargs": config["env_kwargs"],
        "machine": info.get("machine"),
        "eval": config["eval"],
    }


#: The hyperparameters quoted in the report (when a run has them).
KEY_HYPERPARAMS = (
    "n_envs",
    "policy_kwargs",
    "learning_rate",
    "batch_size",
    "n_steps",
    "n_epochs",
    "buffer_size",
    "learning_starts",
    "train_freq",
    "gradient_steps",
    "gamma",
    "replay_buffer_kwargs",
    "ent_coef",
)


def _key_hyperparams(hp: dict[str, Any]) -> dict[str, Any]:
    return {k: hp[k] for k in KEY_HYPERPARAMS if k in hp}


def _best(stats: dict, env_id: str, policies: list[str]) -> str | None:
    """The policy with the highest held rate on ``env_id``, ties broken by the lower mean IAE."""
    present = [p for p in policies if (env_id, p) in stats]
    if not present:
        return None
    return min(present, key=lambda p: (-stats[(env_id, p)]["held"][0], stats[(env_id, p)]["IAE"][0]))


#: How :func:`compare` decides, quoted in the report.
VERDICT_RULE = (
    "an agent matches a controller when their held rates (inside the tolerance at the end and on 90% of the last "
    "2 s) are within 10 points and their mean IAEs within 10% of each other; otherwise the higher held rate wins, "
    "and at an equal held rate the lower mean IAE."
)


def compare(agent: tuple[float, float], controller: tuple[float, float]) -> str:
    """``"beats"``, ``"matches"`` or ``"trails"`` for (held rate, mean IAE) pairs (:data:`VERDICT_RULE`)."""
    (sa, ia), (sc, ic) = agent, controller
    if abs(sa - sc) <= 0.1 and abs(ia - ic) <= 0.1 * max(abs(ic), 1e-12):
        return "matches"
    if sa != sc:
        return "beats" if sa > sc else "trails"
    return "beats" if ia < ic else "trails"


def verdict_text(
    stats: dict,
    env_ids: list[str],
    controllers: list[str],
    agents: list[str],
    runs: list[dict[str, Any]],
    tolerance: float = 0.03,
) -> str:
    """Best agent against best controller per object, and what the agents cost; every number from the data.

    Besides the verdict of :func:`compare`, the table says whether each side *holds* the target, i.e. ends its
    15 s episodes with a mean final ``||e1||`` within the success ``tolerance``.
    """
    if not controllers or not agents:
        return "No verdict: it needs both controllers and agents."
    table = []
    verdicts, loose = [], []
    for env_id in env_ids:
        c, a = _best(stats, env_id, controllers), _best(stats, env_id, agents)
        if c is None or a is None:
            continue
        cs, as_ = stats[(env_id, c)], stats[(env_id, a)]
        v = compare((as_["held"][0], as_["IAE"][0]), (cs["held"][0], cs["IAE"][0]))
        verdicts.append(v)
        drifts = cs["final_error"][0] <= tolerance < as_["final_error"][0]  # the controller holds, the agent not
        if drifts:
            loose.append(f"{a} on {object_name(env_id)} ({as_['final_error'][0] / cs['final_error'][0]:.1f}x {c}'s)")
        table.append([
            object_name(env_id),
            f"{c}: {cs['held'][0]:.0%}, {cs['IAE'][0]:.3f}, {cs['final_error'][0]:.4f}",
            f"{a}: {as_['held'][0]:.0%}, {as_['IAE'][0]:.3f}, {as_['final_error'][0]:.4f}",
            f"{v} the controllers{'; reaches the target but does not hold it' if drifts else ''}",
        ])  # fmt: skip
    header = ["object", "best controller: held, IAE, final ‖e1‖", "best agent: held, IAE, final ‖e1‖", "the best agent"]
    lines = [
        md_table(header, table),
        "",
        f"Rule: {VERDICT_RULE} Holding the target: a mean final ‖e1‖ within the success tolerance ({tolerance:g}).",
        "",
    ]
    if loose:
        lines += [
            "Reaching is not holding: the best agent reaches the tolerance but drifts off it again, ending the "
            f"episodes with a larger final ‖e1‖ than the tolerance: {'; '.join(loose)}."
            + (
                " The agents were trained (and evaluated during training) on episodes that end at the first "
                "success, so they never learned what to do after it."
                if all(r.get("env_kwargs", {}).get("terminate_on_success", True) for r in runs)
                else ""
            ),
            "",
        ]
    by_algo: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        by_algo[r.get("label", DISPLAY_NAMES[r["algo"]])].append(r)
    costs = []
    for name in agents:
        rs = by_algo.get(name, [])
        walls = [r["wall_s"] for r in rs if r["wall_s"]]
        steps = [r["timesteps"] for r in rs if r["timesteps"]]
        if rs:
            n_steps = int(np.median(steps))
            costs.append(
                f"{name}: {len(rs)} run{'s' if len(rs) != 1 else ''} of {n_steps:,} env steps "
                f"({n_steps // MAX_EPISODE_STEPS:,} episodes){' each' if len(rs) != 1 else ''}, "
                f"median {_duration(float(np.median(walls)))} of training wall time per run"
            )
    words = {"beats": "beats it on", "matches": "matches it on", "trails": "trails on"}
    counts = [f"{words[v]} {verdicts.count(v)}" for v in ("beats", "matches", "trails") if verdicts.count(v)]
    summary = counts[0] if len(counts) == 1 else ", ".join(counts[:-1]) + " and " + counts[-1]
    noun = "object" if len(verdicts) == 1 else "objects"
    lines.append(
        f"Against the best controller, the best agent {summary} of the {len(verdicts)} {noun}. Cost: "
        + "; ".join(costs)
        + ". The controllers need no training: they estimate the Jacobian online within each episode."
    )
    return "\n".join(lines)


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min" if seconds < 7200 else f"{seconds / 3600:.2f} h"


def _runs_table(runs: list[dict[str, Any]]) -> str:
    """The runs table of the report: one row per training run."""
    table = [
        [r.get("label", DISPLAY_NAMES[r["algo"]]), object_name(r["env_id"]), r["seed"], r["timesteps"],
         _duration(r["wall_s"]),
         "—" if r["env_steps_per_s"] is None else f"{r['env_steps_per_s']:.0f}", r["n_envs"],
         json.dumps(r["env_kwargs"]) if r["env_kwargs"] else "—"]
        for r in runs
    ]  # fmt: skip
    header = ["algorithm", "object", "seed", "env steps", "wall time", "env steps/s (no eval)", "n_envs", "env kwargs"]
    return md_table(header, table)


def _held_cell(r: dict[str, Any]) -> str:
    return f"{r['held']}/{r['n']} ({r['held'] / r['n']:.0%})" if r["n"] else "-"


def demos_lines(summary: dict[str, Any], source: str) -> list[str]:
    """The section on learning from the controllers' demonstrations, from ``shapeservo bc``'s ``summary.json``.

    One row per object: the BC policy against the demonstrating controller on the same tasks (held, final
    contour distance), then one row per demonstration-seeded RL variant. Numbers are quoted, not rescored:
    the command that measured them is named (``summary["command"]``) with its task seeds.
    """
    ctrl = summary["controller"]
    seeds = summary["seeds"]
    where = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    rows = []
    for r in summary["results"]:
        rows.append([r["object"], "BC", _held_cell(r["bc"]), f"{r['bc']['final_contour_distance_median']:.2f}",
                     _held_cell(r["controller"]), f"{r['controller']['final_contour_distance_median']:.2f}"])
    by_object = {r["object"]: r["controller"] for r in summary["results"]}
    for r in summary.get("rl", []):
        c = by_object.get(r["object"])
        rows.append([r["object"], f"{r['name']} ({r['steps']:,} env steps)", _held_cell(r),
                     f"{r['final_contour_distance_median']:.2f}",
                     _held_cell(c) if c else "-", f"{c['final_contour_distance_median']:.2f}" if c else "-"])
    bc_held = sum(r["bc"]["held"] for r in summary["results"])
    ctrl_held = sum(r["controller"]["held"] for r in summary["results"])
    n = sum(r["bc"]["n"] for r in summary["results"])
    return [
        "## Learning from the controllers' demonstrations",
        "",
        f"Measured by `{summary['command']}` ({summary['finished'][:10]}; details, datasets and training in "
        f"`docs/bc.md`; numbers from `{source}`), on the reporting task seeds {where} "
        f"({len(seeds)} per object): behaviour cloning on {ctrl}'s Minari datasets and SAC+HER with its replay "
        f"buffer pre-filled from them, against {ctrl} on the same tasks. Over the objects BC holds "
        f"{bc_held}/{n}, {ctrl} {ctrl_held}/{n}.",
        "",
        md_table(["object", "policy", "held", "final contour dist. (px, median)", f"{ctrl} held",
                  f"{ctrl} final contour dist. (px, median)"], rows),
    ]


def write_report(path: Path, out: Path, env_ids: list[str], tables: dict[str, str], meta: dict[str, Any]) -> None:
    """``docs/rl.md``: budget, seeds, wall times and machines, the tables and the figures."""
    rel = os.path.relpath(out, path.parent)
    runs = meta["runs"]
    budgets = sorted({r["budget"] for r in runs})
    evals = sorted({(r["eval"]["freq"], len(r["eval"]["seeds"]), r["eval"]["max_steps"]) for r in runs})
    train_seeds = sorted({r["seed"] for r in runs})
    machines = sorted({r["machine"] for r in runs if r["machine"]})
    total_train = sum(r["wall_s"] or 0.0 for r in runs)
    seeds = meta["seeds"]
    parts = [
        "# RL baselines against the reference controllers",
        "",
        f"Generated by `{meta['command']}` from the runs of `scripts/train.py`. Do not edit by hand: "
        "rerun the commands.",
        "",
        "## Setup",
        "",
        f"- Budget: {', '.join(f'{b:,}' for b in budgets)} env steps per run; training seeds "
        f"{', '.join(map(str, train_seeds))}; total training wall time {_duration(total_train)}.",
        f"- Scoring: the final model of every run and the controllers "
        f"({', '.join(meta['controllers']) or 'none'}) on the default env of each object, task seeds "
        f"{seeds[0]}-{seeds[-1]} ({len(seeds)} task{'s' if len(seeds) > 1 else ''}, the controllers' seeds), "
        "deterministic actions; "
        f"{_duration(meta['scoring_wall_s'])} with {meta['workers']} worker(s).",
        f"- Training machine(s): {'; '.join(machines) or 'unknown'}. Scoring machine: {meta['machine']}.",
        "- Hyperparameters: `baselines/rl/hyperparams.py` (observations normalised by `VecNormalize` over "
        "all three keys; rewards not; HER relabels the raw goals stored in the buffer).",
        "- Learning curves: during training the deterministic policy was evaluated "
        + "; ".join(
            f"every {f:,} env steps on the first {n} task seeds" + (f" (capped at {m} steps)" if m else "")
            for f, n, m in evals
        )
        + ", on the run's training env (episodes end at the first success, unless the run trained with "
        "`terminate_on_success=False`, see the env kwargs of the runs table): the curves show the success rate "
        "and T_max, which mean the same there as in the tables (full 15 s episodes), and, for runs on full-length "
        "episodes, the held rate (dotted); the controllers' mean T_max on the scoring tasks is dashed. They are "
        "curves only: no model was selected on the task seeds.",
    ]
    if meta["max_steps"] is not None:
        parts.append(f"- **Episodes capped at {meta['max_steps']} steps** (a quick check, not the protocol's 450).")
    for algo, hp in meta.get("hyperparams", {}).items():
        parts.append(f"- {DISPLAY_NAMES[algo]}: " + ", ".join(f"`{k}={json.dumps(v)}`" for k, v in hp.items()))
    parts += [
        "",
        "## Verdict",
        "",
        meta.get("verdict", ""),
    ]
    parts += [
        "",
        "Each cell is mean ± std over episodes (for an agent: all training seeds x task seeds); t_d and t_s "
        "over the episodes that reach them (count in brackets when not all).",
    ]
    if meta.get("demos"):
        parts += ["", *demos_lines(meta["demos"]["summary"], meta["demos"]["path"])]
    parts += [
        "",
        "## Runs",
        "",
        _runs_table(runs),
        "",
    ]
    for env_id in env_ids:
        name = object_name(env_id)
        parts += [
            f"## {name}",
            "",
            tables[env_id],
            "",
            f"![learning curves]({rel}/learning_{name}.png)",
            "",
            f"![errors, task seed {seeds[0]}]({rel}/errors_{name}.png)",
            "",
        ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts))

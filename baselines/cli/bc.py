"""Behaviour cloning on the controllers' Minari datasets, and demonstration-seeded SAC+HER; logic in baselines.rl.bc.

    shapeservo bc                                     # FTSMC datasets (built if missing), BC per object -> docs/bc.md
    shapeservo bc --objects RigidBox --episodes 30 --seeds 10 --rl-steps 20000   # + SAC+HER with / without demos
    shapeservo bc --objects RigidBox --episodes 3 --seeds 2 --max-steps 40 --out /tmp/bc --report /tmp/bc.md

(``python scripts/bc.py`` takes the same options.) The datasets are ``shapeservo/<object>/<controller>-v6`` under
Minari's root (``--root``, else MINARI_DATASETS_PATH, else ~/.minari/datasets); a missing one is recorded first
(baselines/datasets.py: dataset seeds 3000, 3001, ...). One BC policy per object (baselines/rl/bc.py) is trained on
its dataset and saved in <out>/<Object>/; it and the demonstrating controller are scored by the harness on the
reporting seeds 1000, 1001, ... on the evaluation protocol's env (terminate_on_success=False). With --rl-steps,
SAC+HER is trained on one object twice at the same seed and budget, its replay buffer pre-filled from the dataset
(baselines/rl/demos.py) and not, under <out>/rl/{demos,plain}/, and both are scored the same way. The Markdown
report (--report) is generated from the measurements. Needs the ``rl`` and ``data`` extras.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode, task_seeds

BC_NAME = "BC"
DEFAULT_EPISODES = 30
SCORE_KEYS = ("held", "reached", "final_contour_distance", "IAE", "final_error", "failure")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo bc`` / ``scripts/bc.py``."""
    from baselines.datasets import MAX_EPISODES
    from baselines.rl.bc import BCConfig

    d = BCConfig()
    pos, nat = options.positive_int, options.non_negative_int
    options.add_objects(parser, None, "objects (default: all six)")
    parser.add_argument("--controller", choices=list(CONTROLLERS), default="FTSMC",
                        help="the demonstrating controller (default FTSMC)")
    parser.add_argument("--episodes", type=options.int_in(1, MAX_EPISODES), default=DEFAULT_EPISODES, metavar="N",
                        help=f"episodes of a dataset that must be recorded, seeds 3000, 3001, ... "
                        f"(default {DEFAULT_EPISODES}; an existing dataset is used as it is)")
    parser.add_argument("--root", type=Path, default=None, metavar="DIR",
                        help="Minari's datasets folder (default: MINARI_DATASETS_PATH, else ~/.minari/datasets)")
    options.add_seeds(parser, 10, "reporting seeds per object (1000, 1001, ...)", high=options.MAX_SEEDS)
    parser.add_argument("--max-steps", type=pos, default=None, metavar="N",
                        help="cut the datasets' and the scored episodes after N steps (quick checks only)")
    group = parser.add_argument_group("behaviour cloning (baselines/rl/bc.py)")
    group.add_argument("--hidden", type=pos, nargs="*", default=list(d.hidden), metavar="W",
                       help=f"hidden layer widths (none: a linear policy; default {' '.join(map(str, d.hidden))})")
    group.add_argument("--epochs", type=pos, default=d.max_epochs, metavar="N",
                       help=f"most epochs (default {d.max_epochs})")
    group.add_argument("--patience", type=pos, default=d.patience, metavar="N",
                       help=f"epochs without a lower validation loss before stopping (default {d.patience})")
    group.add_argument("--batch-size", type=pos, default=d.batch_size, metavar="N",
                       help=f"default {d.batch_size}")
    group.add_argument("--lr", type=options.positive_float, default=d.learning_rate,
                       help=f"Adam learning rate (default {d.learning_rate:g})")
    group.add_argument("--val-fraction", type=float, default=d.val_fraction, metavar="F",
                       help=f"share of the episodes held out for early stopping, in [0, 1) (default {d.val_fraction})")
    group.add_argument("--include-failed", action="store_true", help="also train on failed episodes")
    group.add_argument("--train-seed", type=nat, default=0, help="seed of the BC fits and of the RL runs (default 0)")
    rl = parser.add_argument_group("demonstration-seeded SAC+HER (baselines/rl/demos.py)")
    rl.add_argument("--rl-steps", type=nat, default=0, metavar="N",
                    help="env steps of each SAC+HER run, with and without demos (0: no RL; default 0)")
    rl.add_argument("--rl-object", type=options.object_name, default=None, metavar="OBJECT",
                    help="the object of the RL runs (default: the first of --objects)")
    parser.add_argument("--torch-threads", type=pos, default=1, metavar="N", help="torch threads (default 1)")
    options.add_out(parser, "runs/bc", "BC models, score tables and the RL runs")
    options.add_report(parser, "docs/bc.md", "the Markdown report")
    options.add_workers(parser, 1, "processes recording missing datasets")
    parser.add_argument("--from-json", type=Path, default=None, metavar="FILE",
                        help="write the report (and its figure) again from a saved summary.json (e.g. "
                        "docs/bc/summary.json) without measuring anything")


def _config(args: argparse.Namespace) -> Any:
    from baselines.rl.bc import BCConfig

    return BCConfig(hidden=tuple(args.hidden), learning_rate=args.lr, batch_size=args.batch_size,
                    max_epochs=args.epochs, patience=args.patience, val_fraction=args.val_fraction,
                    include_failed=args.include_failed, seed=args.train_seed)


def score(env_id: str, policy: Any, name: str, seeds: list[int], max_steps: int | None) -> list[dict[str, Any]]:
    """Harness rows of ``policy`` on ``seeds`` (the protocol's env)."""
    env = gym.make(env_id, **EVAL_ENV_KWARGS)
    try:
        if policy is None:  # a controller, built for this env
            policy = CONTROLLERS[name].from_env(env)
        return [run_episode(env, policy, s, policy_name=name, max_steps=max_steps).summary() for s in seeds]
    finally:
        env.close()


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Held and reached counts, medians of the final contour distance (px) and the IAE, failures."""
    return {
        "n": len(rows),
        "held": int(sum(bool(r["held"]) for r in rows)),
        "reached": int(sum(bool(r["reached"]) for r in rows)),
        "final_contour_distance_median": float(np.median([r["final_contour_distance"] for r in rows])),
        "IAE_median": float(np.median([r["IAE"] for r in rows])),
        "final_error_median": float(np.median([r["final_error"] for r in rows])),
        "failed": int(sum(bool(r["failure"]) for r in rows)),
    }


def _ensure_datasets(args: argparse.Namespace, objects: list[str], invocation: options.Invocation) -> dict:
    from minari.storage import get_dataset_path

    from baselines.datasets import dataset_id, datasets_root, make_datasets

    with datasets_root(args.root) as where:
        missing = [o for o in objects if not get_dataset_path(dataset_id(o, args.controller)).exists()]
    home = Path.home()
    shown = f"~/{where.relative_to(home)}" if where.is_relative_to(home) else str(where)
    built = {"root": shown, "built": missing, "wall_s": 0.0}
    if missing:
        print(f"recording {len(missing)} dataset(s) of {args.controller}: {', '.join(missing)}")
        t0 = time.perf_counter()
        make_datasets(missing, [args.controller], args.episodes, root=args.root, max_steps=args.max_steps,
                      workers=args.workers, progress=print, command=invocation.command())
        built["wall_s"] = time.perf_counter() - t0
    return built


def _dataset_row(data: Any) -> dict[str, Any]:
    from baselines.rl.bc import episode_failed

    meta = list(data.storage.get_episode_metadata(range(data.total_episodes)))
    seeds = [int(m["seed"]) for m in meta]
    extra = data.storage.metadata.get("shapeservo", {})
    return {
        "dataset_id": data.spec.dataset_id,
        "episodes": int(data.total_episodes),
        "steps": int(data.total_steps),
        "failed": int(sum(episode_failed(ep) for ep in data.iterate_episodes())),
        "held": int(sum(bool(m["held"]) for m in meta)),
        "seeds": f"{min(seeds)}-{max(seeds)}",
        "max_steps": extra.get("max_steps"),
        "command": extra.get("command"),
    }


def _check_reusable(layout: Any, steps: int, demos: tuple[str, ...]) -> None:
    """Raise ``ValueError`` unless the finished run in ``layout`` was trained for ``steps`` on ``demos``."""
    saved = json.loads(layout.config.read_text())
    saved_demos = tuple((saved.get("demos") or {}).get("datasets", ()))
    if saved.get("steps") != steps or saved_demos != tuple(demos):
        raise ValueError(
            f"{layout.root} holds a run of {saved.get('steps')} steps on demos {list(saved_demos)}, not {steps} on "
            f"{list(demos)}: remove it or pass another --out"
        )


def _rl_runs(args: argparse.Namespace, obj: str, did: str, seeds: list[int]) -> list[dict[str, Any]]:
    from baselines.datasets import datasets_root
    from baselines.rl.agent import load_agent
    from baselines.rl.training import TrainConfig, train

    out = []
    for variant, demos in (("demos", (did,)), ("plain", ())):
        folder = args.out / "rl" / variant
        if demos:  # keyed by the dataset (its version included): new demonstrations train afresh
            folder = folder / did.rsplit("/", 1)[-1]
        config = TrainConfig(algo="sac_her", env_id=obj, steps=args.rl_steps, seed=args.train_seed,
                             out=folder, eval_freq=0, checkpoint_freq=0, progress=False,
                             torch_threads=args.torch_threads, demos=demos)
        layout = config.layout
        reused = layout.final_model.exists()
        if reused:
            _check_reusable(layout, args.rl_steps, demos)
            print(f"SAC+HER ({variant}) on {obj}: using the model in {layout.root}")
        else:
            print(f"SAC+HER ({variant}) on {obj}: {args.rl_steps} steps -> {layout.root}")
            with datasets_root(args.root):
                train(config)
        info = json.loads(layout.train_info.read_text())
        saved = json.loads(layout.config.read_text())
        name = "SAC+HER + demos" if demos else "SAC+HER"
        rows = score(shapeservo_gym.resolve_env_id(obj), load_agent(layout.root), name, seeds, args.max_steps)
        out.append({"variant": variant, "name": name, "object": obj, "steps": int(info["timesteps"]),
                    "wall_s": float(info["total_wall_s"]), "demos": saved.get("demos"), "reused": reused, "rows": rows,
                    **summarize(rows)})
    return out


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> int:
    """Build missing datasets, fit and score BC per object, optionally the RL pair; write the report."""
    import minari
    import torch

    from baselines.datasets import dataset_id, datasets_root
    from baselines.rl.bc import BCPolicy, load_demonstrations
    from baselines.rl.training import machine

    if args.from_json is not None:
        if not args.from_json.is_file():
            parser.error(f"--from-json {args.from_json}: no such file")
        _write_report(json.loads(args.from_json.read_text()), args.report)
        return 0
    try:
        config = _config(args)
    except (TypeError, ValueError) as exc:
        parser.error(str(exc))
    torch.set_num_threads(args.torch_threads)
    objects = list(args.objects or shapeservo_gym.OBJECT_NAMES)
    rl_object = args.rl_object or objects[0]
    if args.rl_steps and rl_object not in objects:
        parser.error(f"--rl-object {rl_object} is not one of --objects {' '.join(objects)}")
    seeds = task_seeds(args.seeds)
    started = datetime.now(timezone.utc)
    built = _ensure_datasets(args, objects, invocation)
    results, all_rows = [], []
    for obj in objects:
        env_id = shapeservo_gym.resolve_env_id(obj)
        did = dataset_id(obj, args.controller)
        with datasets_root(args.root):
            data = minari.load_dataset(did)
            demos = load_demonstrations(data)
            drow = _dataset_row(data)
        policy = BCPolicy(demos.obs[0].shape[1], demos.actions[0].shape[1], config, name=BC_NAME).fit(demos)
        policy.save(args.out / obj)
        info = policy.info
        print(f"{obj}: BC on {did} ({drow['episodes']} episodes, {drow['steps']} steps): {info['epochs']} epochs, "
              f"best {info['best_epoch']} (validation MSE {info['best_val_loss']}), {info['wall_s']:.1f} s")
        t0 = time.perf_counter()
        bc_rows = score(env_id, policy, BC_NAME, seeds, args.max_steps)
        ctrl_rows = score(env_id, None, args.controller, seeds, args.max_steps)
        score_s = time.perf_counter() - t0
        bc, ctrl = summarize(bc_rows), summarize(ctrl_rows)
        print(f"{obj}: held BC {bc['held']}/{bc['n']}, {args.controller} {ctrl['held']}/{ctrl['n']} ({score_s:.0f} s)")
        results.append({"object": obj, "dataset": drow, "bc_info": info, "bc": bc, "controller": ctrl,
                        "score_s": score_s})
        all_rows += bc_rows + ctrl_rows
    rl = _rl_runs(args, rl_object, dataset_id(rl_object, args.controller), seeds) if args.rl_steps else []
    for r in rl:
        all_rows += r["rows"]
    args.out.mkdir(parents=True, exist_ok=True)
    _write_csv(all_rows, args.out / "scores.csv")
    summary = {"command": invocation.command(), "machine": machine(), "started": started.isoformat(timespec="seconds"),
               "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"), "controller": args.controller,
               "seeds": seeds, "max_steps": args.max_steps, "out": str(args.out), "bc_config": config.to_dict(),
               "datasets": built, "results": results, "rl": [{k: v for k, v in r.items() if k != "rows"} for r in rl]}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"scores: {args.out / 'scores.csv'}, summary: {args.out / 'summary.json'}")
    if args.report is not None:
        _write_report(summary, args.report)
    return 0


def _write_report(summary: dict[str, Any], path: Path) -> None:
    """The Markdown report at ``path``, its loss figure and a copy of ``summary`` in ``<path stem>/``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = path.parent / path.stem / "bc_losses.png"
    plot_losses(summary, figure)
    summary = {**summary, "figure": str(figure.relative_to(path.parent))}
    path.write_text(report(summary))
    (figure.parent / "summary.json").write_text(json.dumps(summary, indent=2))  # what docs/rl.md quotes
    print(f"report: {path}, figure: {figure}, summary: {figure.parent / 'summary.json'}")


def plot_losses(summary: dict[str, Any], path: Path) -> None:
    """Training and validation MSE per epoch, one panel per object; the zero action's validation MSE dashed."""
    from baselines.reporting import subplots

    res = summary["results"]
    fig, axes = subplots(1, len(res), figsize=(2.6 * len(res) + 0.6, 2.8), squeeze=False, sharey=True)
    for ax, r in zip(axes[0], res):
        hist, info = r["bc_info"]["history"], r["bc_info"]
        epochs = [h["epoch"] for h in hist]
        ax.plot(epochs, [h["train_loss"] for h in hist], label="train")
        if info["best_val_loss"] is not None:
            ax.plot(epochs, [h["val_loss"] for h in hist], label="validation")
            ax.axhline(info["val_zero_loss"], color="k", ls="--", lw=0.8, label="zero action (val.)")
            ax.axvline(info["best_epoch"], color="grey", ls=":", lw=0.8)
        ax.set_title(r["object"], fontsize=9)
        ax.set_xlabel("epoch")
    axes[0][0].set_ylabel("MSE (normalised action)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    keys = ["env_id", "policy", "seed", *SCORE_KEYS, "steps"]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _held(s: dict[str, Any]) -> str:
    return f"{s['held']}/{s['n']} ({s['held'] / s['n']:.0%})"


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def _recorded_by(results: list[dict[str, Any]]) -> str:
    commands = sorted({r["dataset"]["command"] for r in results if r["dataset"].get("command")})
    return f" Recorded by {', '.join(f'`{c}`' for c in commands)}." if commands else ""


def report(summary: dict[str, Any]) -> str:
    """The Markdown report of a :func:`run` summary (every number from the summary)."""
    from baselines.rl.bc import OBS_KEYS, STD_FLOOR

    res, ctrl_name, cfg = summary["results"], summary["controller"], summary["bc_config"]
    seeds = summary["seeds"]
    built = summary["datasets"]
    version = res[0]["dataset"]["dataset_id"].rsplit("-v", 1)[-1] if res else "?"  # the ids the run read
    hidden = " x ".join(map(str, cfg["hidden"])) or "none (linear)"
    lines = [
        "# Behaviour cloning and demonstration-seeded SAC+HER on the controllers' datasets",
        "",
        f"Generated by `{summary['command']}` (baselines/cli/bc.py). Do not edit by hand: rerun the command.",
        "",
        "## Setup",
        "",
        f"- Run {summary['started']} to {summary['finished']} (UTC) on {summary['machine']}.",
        f"- Demonstrations: {ctrl_name}'s Minari datasets `shapeservo/<object>/{ctrl_name.lower()}-v{version}` "
        f"(baselines/datasets.py; dataset seeds 3000+, the evaluation protocol's env, 450-step episodes), under "
        f"`{built['root']}`"
        + (f"; recorded by this command for {', '.join(built['built'])} in {_minutes(built['wall_s'])}."
           if built["built"] else "; all found, not recorded by this command.")
        + _recorded_by(res),
        "- BC policy (baselines/rl/bc.py; the `imitation` library's latest release, 1.0.1, requires gymnasium~=0.29 "
        "and stable-baselines3~=2.2.1, so it is not used): input the flattened Dict observation "
        f"({' + '.join(f'`{k}`' for k in OBS_KEYS)}, 36 numbers), standardised per dimension with the training "
        f"split's mean and standard deviation (floored at {STD_FLOOR}); an MLP with hidden layers {hidden} "
        f"(ReLU), linear output, actions clipped to [-1, 1]; mean squared error on the (observation, action) "
        f"pairs, Adam (learning rate {cfg['learning_rate']:g}, batch {cfg['batch_size']}, weight decay "
        f"{cfg['weight_decay']:g}); {cfg['val_fraction']:.0%} of the episodes held out for validation, early "
        f"stopping after {cfg['patience']} epochs without a lower validation MSE (at most {cfg['max_epochs']}), "
        f"the best epoch's weights kept; failed episodes {'included' if cfg['include_failed'] else 'left out'}; "
        f"seed {cfg['seed']}.",
        f"- Scoring: the harness (baselines.evaluation.run_episode) on the reporting seeds {seeds[0]}-{seeds[-1]} "
        f"({len(seeds)} task(s) per object), the evaluation protocol's env (terminate_on_success=False), "
        f"deterministic actions; the demonstrating controller {ctrl_name} on the same tasks."
        + (f" Episodes cut at {summary['max_steps']} steps (a quick check)." if summary["max_steps"] else ""),
        "",
        "## Datasets and training",
        "",
        "| object | dataset | episodes (failed) | steps | controller held on its dataset | train / val episodes "
        "| epochs (best) | validation MSE (zero action) | training wall time |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res:
        d, i = r["dataset"], r["bc_info"]
        mse = "—" if i["best_val_loss"] is None else f"{i['best_val_loss']:.4f} ({i['val_zero_loss']:.4f})"
        lines.append(
            f"| {r['object']} | `{d['dataset_id']}` | {d['episodes']} ({d['failed']}) | {d['steps']} | "
            f"{d['held']}/{d['episodes']} | {len(i['train_episodes'])} / {len(i['val_episodes'])} | "
            f"{i['epochs']} ({i['best_epoch']}) | {mse} | {i['wall_s']:.1f} s |"
        )
    worse = [r["object"] for r in res if r["bc_info"]["best_val_loss"] is not None
             and r["bc_info"]["best_val_loss"] >= r["bc_info"]["val_zero_loss"]]
    lines += [
        "",
        "Validation MSE: of the best epoch on the held-out episodes; in brackets, the MSE of always acting zero "
        f"on the same episodes. The best epoch's MSE is not below the zero action's on {len(worse)} of {len(res)} "
        "object(s)" + (f" ({', '.join(worse)})." if worse else "."),
    ]
    if summary.get("figure"):
        lines += ["", f"![BC training and validation MSE per epoch]({summary['figure']})"]
    lines += [
        "",
        "## BC against the demonstrating controller",
        "",
        f"| object | BC held | {ctrl_name} held | BC reached | {ctrl_name} reached | BC final contour dist. (px, "
        f"median) | {ctrl_name} final contour dist. (px, median) | BC IAE (median) | {ctrl_name} IAE (median) "
        "| BC failures |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res:
        b, c = r["bc"], r["controller"]
        lines.append(
            f"| {r['object']} | {_held(b)} | {_held(c)} | {b['reached']}/{b['n']} | {c['reached']}/{c['n']} | "
            f"{b['final_contour_distance_median']:.2f} | {c['final_contour_distance_median']:.2f} | "
            f"{b['IAE_median']:.3f} | {c['IAE_median']:.3f} | {b['failed']} |"
        )
    bh, ch = sum(r["bc"]["held"] for r in res), sum(r["controller"]["held"] for r in res)
    n = sum(r["bc"]["n"] for r in res)
    equal = [r["object"] for r in res if r["bc"]["held"] >= r["controller"]["held"]]
    lines += [
        "",
        f"Held over the {len(res)} object(s): BC {bh}/{n} ({bh / n:.0%}), {ctrl_name} {ch}/{n} ({ch / n:.0%}) on "
        f"the same tasks. BC holds on at least as many tasks as {ctrl_name} on "
        f"{len(equal)} of {len(res)} object(s)" + (f" ({', '.join(equal)})." if equal else "."),
        "",
        "IAE: sum of ||e1|| dt over the episode (s); final contour distance: the last contour to the goal "
        "contour (px); held: inside the tolerance at the end and on 90% of the last 2 s, no failure "
        "(shapeservo_gym.metrics).",
    ]
    if summary["rl"]:
        rl = summary["rl"]
        demo = next(r for r in rl if r["variant"] == "demos")
        lines += [
            "",
            "## Demonstration-seeded SAC+HER",
            "",
            f"SAC+HER (`sac_her` of baselines/rl/hyperparams.py, unchanged) on {demo['object']}, training seed "
            f"{cfg['seed']}, {demo['steps']} env steps each; *+ demos*: the replay buffer pre-filled before learning "
            f"with the {demo['demos']['transitions']} transitions of {demo['demos']['episodes']} episodes of "
            f"`{', '.join(demo['demos']['datasets'])}` (baselines/rl/demos.py: added episode by episode, so HER "
            "relabels them like the agent's own); the plain run has the same seed, budget and hyperparameters. "
            "No evaluation during training; the final models scored as above."
            + _reused_sentence(rl),
            "",
            "| agent | env steps | training wall time | held | reached | final contour dist. (px, median) | "
            "IAE (median) | failures |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rl:
            lines.append(
                f"| {r['name']} | {r['steps']} | {_minutes(r['wall_s'])} | {_held(r)} | {r['reached']}/{r['n']} | "
                f"{r['final_contour_distance_median']:.2f} | {r['IAE_median']:.3f} | {r['failed']} |"
            )
        plain = next(r for r in rl if r["variant"] == "plain")
        same = next(x for x in res if x["object"] == demo["object"])
        lines += [
            "",
            f"On {demo['object']}: held {demo['held']}/{demo['n']} with demos, {plain['held']}/{plain['n']} "
            f"without, BC {same['bc']['held']}/{same['bc']['n']}, {ctrl_name} "
            f"{same['controller']['held']}/{same['controller']['n']}. One training seed and "
            f"{demo['steps']} env steps ({demo['steps'] / 200_000:.0%} of the project's 200k budget): a first "
            "measurement, not a verdict.",
        ]
    out = summary["out"]
    beside = ""
    if "figure" in summary:
        beside = f" (a copy beside this page: `{Path(summary['figure']).parent}/summary.json`)"
    lines += ["", f"Per-episode rows: `{out}/scores.csv`; the numbers of this page: `{out}/summary.json`{beside}; the "
              f"BC policies: `{out}/<object>/` (`BCPolicy.load`).", ""]
    return "\n".join(lines)


def _reused_sentence(rl: list[dict[str, Any]]) -> str:
    """Which RL models an earlier run of the command trained (found, not retrained): their wall times are its."""
    reused = [r["name"] for r in rl if r.get("reused")]
    if not reused:
        return ""
    if len(reused) == len(rl):
        return (" The models were trained by an earlier run of this command (same options) and reused; the wall "
                "times are that run's (train.json).")
    return (f" {', '.join(reused)} was trained by an earlier run of this command (same options) and reused; its wall "
            "time is that run's (train.json), on a machine that may have been busier or quieter.")

"""The soak and fault run: long random, saturated and zero-action rollouts of every id under every perturbation
family, every transition checked; memory growth per reset and per step (docs/soak.md).

    shapeservo soak --out docs/soak --report docs/soak.md --no-progress      # the documented run (defaults)
    shapeservo soak --objects ElasticCable RigidBox --steps 2000 --resets 100 --workers 1

(``python scripts/soak.py`` takes the same options.) Per id (one process each): ``--steps`` env steps cycling
the conditions (nominal, each family of shapeservo_gym.perturbations at level 3, all four) and the policies
(uniform random, saturated corners held 1-60 steps, zero), checking every observation against
``observation_space`` and for finiteness, every reward, every ``info["failure"]``; an exception is recorded with
its traceback. Then ``--resets`` resets of one env (all families on) after a warm-up, RSS after each: the
least-squares slope is the memory growth per reset. A reset costs about as much as 100-200 steps, hence the
reset-only probe, and a thousand resets by default (method: the docstring of baselines/soak.py).

Writes ``--out``/soak.json (every count, the RSS samples, the tracebacks) and ``--out``/rss.png, and
``--report`` (Markdown) if given; prints the per-id summary. Exit code 1 when any check failed: a violation, an
exception, or a probe growing faster than ``--max-kb-per-reset``. ``--from-json FILE`` measures nothing: it
writes the figure and the report of a saved run again.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import shapeservo_gym
from baselines import soak
from baselines.cli import options
from baselines.markdown import machine_description


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo soak`` / ``scripts/soak.py``."""
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "ids to soak (default: all six)")
    parser.add_argument("--steps", type=options.positive_int, default=100_000, metavar="N",
                        help="env steps of the long run per id (default 100000)")  # fmt: skip
    parser.add_argument("--resets", type=options.non_negative_int, default=1000, metavar="N",
                        help="resets of the memory probe per id, after --warmup-resets; "
                        "0: no probe (default 1000)")  # fmt: skip
    parser.add_argument("--warmup-resets", type=options.non_negative_int, default=soak.WARMUP_RESETS, metavar="N",
                        help=f"resets before the probe's first RSS sample (default {soak.WARMUP_RESETS})")
    parser.add_argument("--seed", type=options.non_negative_int, default=0, metavar="N",
                        help="seed of the episodes and actions (default 0)")  # fmt: skip
    parser.add_argument("--max-kb-per-reset", type=options.positive_float, default=soak.MAX_KB_PER_RESET,
                        metavar="KB", help="fail when the probe's RSS grows faster than this per reset "
                        f"(default {soak.MAX_KB_PER_RESET:g})")  # fmt: skip
    options.add_workers(parser, 1, "processes, one id each")
    options.add_out(parser, "soak", "folder of soak.json and rss.png")
    options.add_report(parser, None, "also write the Markdown report here")
    options.add_no_progress(parser)
    parser.add_argument("--from-json", type=Path, default=None, metavar="FILE",
                        help="run nothing: write the figure (into --out) and --report again from a saved soak.json")


def _json_ready(value: Any) -> Any:
    """NaN -> None (strict JSON), recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def _summary(r: dict[str, Any]) -> str:
    mem = r["memory"] or {}
    fails = ", ".join(f"{k} {v}" for k, v in sorted(r["failures"].items())) or "none"
    per_reset = mem.get("kb_per_reset", math.nan)
    return (f"{r['env_id']}: {r['steps']} steps, {r['episodes']} episodes, {r['violations']} violations, "
            f"{r['exceptions']} exceptions; failures: {fails}; {per_reset:.3f} kB/reset, "
            f"{r['kb_per_1000_steps']:.2f} kB/1000 steps; {r['wall_s']['total']:.0f} s")  # fmt: skip


def _from_json(path: Path) -> dict[str, Any]:
    """A saved run (``soak.json``), its null values back to NaN."""

    def nan(value: Any) -> Any:
        if value is None:
            return math.nan
        if isinstance(value, dict):
            return {k: nan(v) for k, v in value.items()}
        if isinstance(value, list):
            return [nan(v) for v in value]
        return value

    payload = json.loads(path.read_text())
    for r in payload["results"]:
        for key in ("kb_per_1000_steps",):
            r[key] = nan(r[key])
        if r["memory"] is not None:
            r["memory"] = nan(r["memory"])
    return payload


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> int:
    """Run the soak (or load ``--from-json``); write the JSON, the figure and the report; 0 when every check
    passed, else 1.
    """
    if args.from_json is not None:
        payload = _from_json(args.from_json)
        results = payload["results"]
    else:
        date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        t0 = time.perf_counter()
        results = soak.run_soak(args.objects, args.steps, args.resets, args.seed, args.workers,
                                not args.no_progress, args.warmup_resets)
        wall = time.perf_counter() - t0
        payload = {"command": invocation.command(), "machine": machine_description("gymnasium", "pymunk", "numpy"),
                   "date": date, "wall_s": wall, "workers": args.workers, "max_kb_per_reset": args.max_kb_per_reset,
                   "passed": soak.passed(results, args.max_kb_per_reset), "results": results}  # fmt: skip
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "soak.json").write_text(json.dumps(_json_ready(payload), indent=1) + "\n")
    ok = soak.passed(results, payload["max_kb_per_reset"])
    try:
        soak.plot_rss(results, args.out / "rss.png")
    except ModuleNotFoundError as exc:  # matplotlib is in the "eval" extra
        print(f"no figure: {exc}", file=sys.stderr)
    if args.report is not None:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(soak.markdown(results, payload["command"], payload["machine"], payload["date"],
                                             payload["wall_s"], payload["workers"], payload["max_kb_per_reset"]))
    for r in results:
        print(_summary(r))
    print(f"soak {'PASSED' if ok else 'FAILED'} in {payload['wall_s']:.0f} s; details in {args.out / 'soak.json'}")
    return 0 if ok else 1

"""The soak and fault run: long random, saturated and zero-action rollouts of every id under every perturbation
family, with a check of every transition and a measurement of the memory per reset and per step.

For each id, one process (:func:`soak_object`) runs two parts:

1. **Long run** -- ``steps`` env steps (1e5 by default) over episodes that cycle through the
   :data:`CONDITIONS` (nominal, each family of :mod:`shapeservo_gym.perturbations` at level 3, all four
   together; one env instance per condition, ``obs_mode="features"`` and ``contour_source="image"``, the
   defaults the camera's calibration error and occlusion need) and the :data:`POLICIES` (uniform random in the
   action space; saturated: a random corner of ``[-1, 1]^6`` held for 1..:data:`MAX_HOLD` steps, then another;
   zero). Episode ``k`` has condition ``k mod 6`` and policy ``(k // 6) mod 3``, so every 18 episodes cover
   every pair. Every observation (reset's and step's) is checked (:func:`check_observation`: every key of the
   observation space present, finite, in ``observation_space``), every reward finite, every ``info["failure"]``
   one of :data:`FAILURE_KINDS` and a failure terminating the episode. An exception in ``reset`` or ``step`` is
   recorded with its traceback (it ends the episode; the run goes on and reports it). The resident set size is
   sampled every :data:`RSS_EVERY_STEPS` steps: its least-squares slope after the first tenth of the run
   (:data:`STEP_WARMUP_FRACTION`: the envs being built, caches filling) is the growth per 1000 steps; it
   includes the episodes' resets.
2. **Memory probe** -- ``resets`` resets (after :data:`WARMUP_RESETS` warm-up resets) of one env instance, the
   one with all families on (the most code per reset: the object re-draw, a new physics space, the goal seen
   through the miscalibrated camera), each followed by one random step; RSS after each. Why reset-only: a reset
   costs about as much as 100-200 steps (0.05-0.17 s: start deformation and goal sampling drive the physics until
   the object rests), so a thousand resets interleaved with full episodes would cost hours; the long run already
   covers the steps (and its own episode resets), so the probe spends its time on the resets alone. The growth
   per reset is the least-squares slope of RSS against the reset index (:func:`slope`); with RSS quantised to
   4 kB pages and allocator noise of some 10-100 kB, a thousand resets resolve it to about 0.01 kB per reset,
   two orders below the bound :data:`MAX_KB_PER_RESET`.

RSS is read from ``/proc/self/statm`` (:func:`rss_kb`; Linux; NaN elsewhere, and the memory check is then
skipped). Everything is drawn from ``numpy.random.default_rng([seed, i])``, ``i`` the object's index in
:data:`shapeservo_gym.OBJECT_NAMES` (the episodes' reset seeds and the actions), so an id's counts do not depend on
the other ids or on the number of workers. :func:`run_soak` runs the ids (one process per id); :func:`markdown`
writes the report, :func:`plot_rss` the figure.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.markdown import md_table
from shapeservo_gym.perturbations import FAMILIES, PerturbationConfig
from shapeservo_gym.sim.pymunk_fast import fast_path_enabled

#: The conditions of the long run: (name, perturbations); level 3 is each family's strongest.
CONDITIONS: tuple[tuple[str, PerturbationConfig | None], ...] = (
    ("nominal", None),
    *((family, PerturbationConfig.level(family, 3)) for family in FAMILIES),
    ("all", PerturbationConfig.from_levels(**dict.fromkeys(FAMILIES, 3))),
)
#: The action policies of the long run.
POLICIES: tuple[str, ...] = ("random", "saturated", "zero")
#: The failure kinds the env may report in ``info["failure"]`` (None: no failure).
FAILURE_KINDS: tuple[str | None, ...] = (None, "out_of_view", "physics")
#: The saturated policy holds each corner of ``[-1, 1]^6`` for 1..MAX_HOLD steps (uniform).
MAX_HOLD = 60
#: Steps between two RSS samples of the long run.
RSS_EVERY_STEPS = 1000
#: The long run's RSS samples in its first tenth (env construction, caches) are not fitted.
STEP_WARMUP_FRACTION = 0.1
#: Resets of the memory probe not fitted (allocator and caches warming up).
WARMUP_RESETS = 50
#: Violations kept in full per id (all are counted).
MAX_EXAMPLES = 20
#: Default bound on the memory growth per reset (kB): above it the memory check fails.
MAX_KB_PER_RESET = 1.0
#: A run that raises this many times in a row (no step in between) is abandoned (a broken env, not a soak).
MAX_CONSECUTIVE_ERRORS = 20

_PAGE_KB = os.sysconf("SC_PAGE_SIZE") / 1024.0 if hasattr(os, "sysconf") else 4.0


def rss_kb() -> float:
    """The resident set size of this process (kB), from ``/proc/self/statm``; NaN where that is not readable."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * _PAGE_KB
    except (OSError, IndexError, ValueError):
        return math.nan


def slope(x: Sequence[float], y: Sequence[float]) -> float:
    """The least-squares slope of ``y`` against ``x`` (NaN with fewer than two points or a non-finite value).

    Raises:
        ValueError: ``x`` and ``y`` differ in length, or ``x`` is constant (no slope).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1-D of one length, got shapes {x.shape} and {y.shape}")
    if len(x) < 2 or not (np.isfinite(x).all() and np.isfinite(y).all()):
        return math.nan
    dx = x - x.mean()
    ss = float(dx @ dx)
    if ss == 0.0:
        raise ValueError("x is constant: no slope")
    return float(dx @ (y - y.mean()) / ss)


def make_env(env_id: str, perturbations: PerturbationConfig | None) -> gym.Env:
    """The env of one condition: the registered id (its ``TimeLimit``, checkers) with ``perturbations``."""
    return gym.make(env_id, perturbations=perturbations)


def check_observation(space: gym.spaces.Dict, obs: Any) -> list[str]:
    """What is wrong with ``obs`` against the Dict ``space``: missing or extra keys, non-finite values, a value
    outside its space (dtype, shape or bounds); ``[]`` when nothing is.
    """
    if not isinstance(obs, dict):
        return [f"observation is a {type(obs).__name__}, not a dict"]
    problems = [f"extra key {key!r}" for key in obs if key not in space.spaces]
    for key, sub in space.spaces.items():
        if key not in obs:
            problems.append(f"missing key {key!r}")
            continue
        value = np.asarray(obs[key])
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            problems.append(f"{key}: {int(np.size(value) - np.isfinite(value).sum())} non-finite value(s)")
        elif not sub.contains(obs[key]):
            low = float(value.min()) if value.size else math.nan
            high = float(value.max()) if value.size else math.nan
            problems.append(f"{key}: not in {sub} (dtype {value.dtype}, shape {value.shape}, min {low:.6g}, "
                            f"max {high:.6g})")  # fmt: skip
    return problems


def check_step(space: gym.spaces.Dict, obs: Any, reward: Any, terminated: bool, info: dict[str, Any]) -> list[str]:
    """What is wrong with one transition: :func:`check_observation`, a non-finite reward, an unknown failure
    kind, a failure that does not terminate the episode.
    """
    problems = check_observation(space, obs)
    if not np.isfinite(reward):
        problems.append(f"non-finite reward {reward!r}")
    failure = info.get("failure")
    if failure not in FAILURE_KINDS:
        problems.append(f"unknown failure kind {failure!r}")
    elif failure is not None and not terminated:
        problems.append(f"failure {failure!r} without terminated")
    return problems


class ActionSource:
    """The actions of one episode: ``"random"`` (uniform in the Box), ``"saturated"`` (a random corner of
    ``[-1, 1]^6`` held for 1..:data:`MAX_HOLD` steps) or ``"zero"``; float32, from ``rng``.
    """

    def __init__(self, policy: str, space: gym.spaces.Box, rng: np.random.Generator) -> None:
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
        self.policy, self.space, self.rng = policy, space, rng
        self._held = np.zeros(space.shape, dtype=np.float32)
        self._left = 0

    def __call__(self) -> np.ndarray:
        """The next action."""
        if self.policy == "random":
            return self.rng.uniform(self.space.low, self.space.high).astype(np.float32)
        if self.policy == "saturated":
            if self._left == 0:
                self._held = self.rng.choice(np.array([-1.0, 1.0], dtype=np.float32), size=self.space.shape)
                self._left = int(self.rng.integers(1, MAX_HOLD + 1))
            self._left -= 1
            return self._held.copy()
        return np.zeros(self.space.shape, dtype=np.float32)


class _Record:
    """Counts, violation examples and exceptions of one id's run."""

    def __init__(self) -> None:
        self.violations = 0
        self.n_exceptions = 0
        self.examples: list[dict[str, Any]] = []
        self.exceptions: list[dict[str, Any]] = []
        self.steps: Counter[str] = Counter()  # "condition/policy" -> steps
        self.episodes: Counter[str] = Counter()  # "condition/policy" -> episodes
        self.ends: Counter[str] = Counter()  # "success", "truncated", "failure:<kind>", "cut", "exception"
        self.failures: Counter[str] = Counter()  # "condition/kind" -> episodes that ended in that failure

    def problems(self, where: dict[str, Any], problems: list[str]) -> None:
        self.violations += len(problems)
        for p in problems:
            if len(self.examples) < MAX_EXAMPLES:
                self.examples.append({**where, "problem": p})

    def exception(self, where: dict[str, Any], exc: BaseException) -> None:
        self.violations += 1
        self.n_exceptions += 1
        text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        if len(self.exceptions) < MAX_EXAMPLES:
            self.exceptions.append({**where, "error": f"{type(exc).__name__}: {exc}", "traceback": text})


def _episode(
    env: gym.Env, seed: int, actions: ActionSource, budget: int, where: dict[str, Any], rec: _Record
) -> tuple[int, str]:
    """One checked episode of at most ``budget`` steps; returns ``(steps taken, how it ended)``."""
    space = env.observation_space
    try:
        obs, _ = env.reset(seed=seed)
    except Exception as exc:  # noqa: BLE001  (recorded with its traceback and reported, not swallowed)
        rec.exception({**where, "phase": "reset", "step": 0}, exc)
        return 0, "exception"
    rec.problems({**where, "phase": "reset", "step": 0}, check_observation(space, obs))
    for t in range(budget):
        try:
            obs, reward, terminated, truncated, info = env.step(actions())
        except Exception as exc:  # noqa: BLE001
            rec.exception({**where, "phase": "step", "step": t + 1}, exc)
            return t + 1, "exception"
        rec.problems({**where, "phase": "step", "step": t + 1}, check_step(space, obs, reward, terminated, info))
        failure = info.get("failure")
        if failure is not None:
            return t + 1, f"failure:{failure}"
        if terminated:
            return t + 1, "success" if info.get("is_success") else "terminated"
        if truncated:
            return t + 1, "truncated"
    return budget, "cut"


def long_run(
    env_id: str,
    steps: int,
    rng: np.random.Generator,
    rec: _Record,
    conditions: Sequence[tuple[str, PerturbationConfig | None]] = CONDITIONS,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Part 1 of :func:`soak_object`: ``steps`` checked steps cycling conditions and policies (into ``rec``).

    Returns:
        ``{"rss_steps": [...], "rss_kb": [...], "episodes": n}``: the RSS samples (every :data:`RSS_EVERY_STEPS`
        steps) and the number of episodes.
    """
    envs: dict[str, gym.Env] = {}
    total = episode = errors = 0
    rss_steps, rss = [0], [rss_kb()]
    next_sample = RSS_EVERY_STEPS
    while total < steps and errors < MAX_CONSECUTIVE_ERRORS:
        name, cfg = conditions[episode % len(conditions)]
        policy = POLICIES[(episode // len(conditions)) % len(POLICIES)]
        where = {"condition": name, "policy": policy, "episode": episode}
        if name not in envs:
            envs[name] = make_env(env_id, cfg)
        env = envs[name]
        seed = int(rng.integers(2**31))
        n, end = _episode(env, seed, ActionSource(policy, env.action_space, rng), steps - total, where, rec)
        errors = errors + 1 if n == 0 and end == "exception" else 0
        key = f"{name}/{policy}"
        rec.steps[key] += n
        rec.episodes[key] += 1
        rec.ends[end] += 1
        if end.startswith("failure:"):
            rec.failures[f"{name}/{end.removeprefix('failure:')}"] += 1
        total += n
        episode += 1
        while total >= next_sample:
            rss_steps.append(total)
            rss.append(rss_kb())
            next_sample += RSS_EVERY_STEPS
        if progress is not None:
            progress(total)
    for env in envs.values():
        env.close()
    if errors >= MAX_CONSECUTIVE_ERRORS:
        rec.problems({"phase": "run"}, [f"abandoned after {errors} exceptions in a row at step {total}"])
    return {"rss_steps": rss_steps, "rss_kb": rss, "episodes": episode, "steps": total}


def memory_probe(
    env_id: str,
    resets: int,
    rng: np.random.Generator,
    rec: _Record,
    perturbations: PerturbationConfig | None = CONDITIONS[-1][1],
    warmup: int = WARMUP_RESETS,
) -> dict[str, Any]:
    """Part 2 of :func:`soak_object`: RSS after each of ``resets`` resets (and one step) of one env, after
    ``warmup`` resets; the observations are checked too (into ``rec``).

    Returns:
        ``{"rss_kb": [...], "kb_per_reset": slope, "start_kb", "end_kb", "warmup": warmup}``.
    """
    env = make_env(env_id, perturbations)
    where = {"condition": "memory_probe", "policy": "random"}
    rss = []
    for i in range(warmup + resets):
        _episode(env, int(rng.integers(2**31)), ActionSource("random", env.action_space, rng), 1,
                 {**where, "episode": i}, rec)  # fmt: skip
        if i >= warmup:
            rss.append(rss_kb())
    env.close()
    per_reset = slope(np.arange(len(rss)), rss) if len(rss) >= 2 else math.nan
    return {
        "rss_kb": rss,
        "kb_per_reset": per_reset,
        "start_kb": rss[0] if rss else math.nan,
        "end_kb": rss[-1] if rss else math.nan,
        "warmup": warmup,
    }


def soak_object(
    name: str, steps: int, resets: int, seed: int, progress: bool = False, warmup: int = WARMUP_RESETS
) -> dict[str, Any]:
    """The soak of one object (both parts, see the module docstring); a JSON-ready dict."""
    env_id = shapeservo_gym.resolve_env_id(name)
    rng = np.random.default_rng([seed, shapeservo_gym.OBJECT_NAMES.index(shapeservo_gym.object_name(name))])
    rec = _Record()
    t0 = time.perf_counter()
    report = _progress_printer(shapeservo_gym.object_name(name), steps) if progress else None
    run = long_run(env_id, steps, rng, rec, progress=report)
    t1 = time.perf_counter()
    memory = memory_probe(env_id, resets, rng, rec, warmup=warmup) if resets > 0 else None
    t2 = time.perf_counter()
    fit = [i for i, n in enumerate(run["rss_steps"]) if n >= STEP_WARMUP_FRACTION * steps]
    xs, ys = [run["rss_steps"][i] for i in fit], [run["rss_kb"][i] for i in fit]
    per_1000 = 1000.0 * slope(xs, ys) if len(xs) >= 3 else math.nan
    return {
        "object": shapeservo_gym.object_name(name),
        "env_id": env_id,
        "seed": seed,
        "steps": run["steps"],
        "episodes": run["episodes"],
        "violations": rec.violations,
        "exceptions": rec.n_exceptions,
        "examples": rec.examples,
        "exception_details": rec.exceptions,
        "steps_by_cell": dict(rec.steps),
        "episodes_by_cell": dict(rec.episodes),
        "ends": dict(rec.ends),
        "failures": dict(rec.failures),
        "rss_steps": run["rss_steps"],
        "rss_steps_kb": run["rss_kb"],
        "kb_per_1000_steps": per_1000,
        "memory": memory,
        "pymunk_fast_path": fast_path_enabled(),
        "wall_s": {"long_run": t1 - t0, "memory_probe": t2 - t1, "total": t2 - t0},
    }


def _progress_printer(name: str, steps: int) -> Callable[[int], None]:
    marks = iter(range(1, 11))
    state = {"next": next(marks)}
    t0 = time.perf_counter()

    def report(total: int) -> None:
        if state["next"] is None or total < state["next"] * steps / 10:
            return
        while state["next"] is not None and total >= state["next"] * steps / 10:
            state["next"] = next(marks, None)
        print(f"[soak] {name}: {total}/{steps} steps ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    return report


def run_soak(
    objects: Iterable[str],
    steps: int,
    resets: int,
    seed: int,
    workers: int = 1,
    progress: bool = False,
    warmup: int = WARMUP_RESETS,
) -> list[dict[str, Any]]:
    """:func:`soak_object` for each object, in the given order; ``workers > 1``: a process pool, one fresh
    process per object (so each object's RSS is its own); ``workers == 1``: in this process, one after the other.
    """
    objects = list(objects)
    if workers <= 1 or len(objects) <= 1:
        return [soak_object(name, steps, resets, seed, progress, warmup) for name in objects]
    from concurrent.futures import ProcessPoolExecutor, as_completed

    kwargs: dict[str, Any] = {"max_tasks_per_child": 1} if sys.version_info >= (3, 11) else {}
    with ProcessPoolExecutor(max_workers=min(workers, len(objects)), **kwargs) as pool:
        futures = [pool.submit(soak_object, name, steps, resets, seed, progress, warmup) for name in objects]
        for future in as_completed(futures):  # one line per finished id, for the log of a long run
            r = future.result()
            print(f"[soak] {r['object']} done: {r['steps']} steps, {r['violations']} violations, "
                  f"{r['wall_s']['total']:.0f} s", file=sys.stderr, flush=True)  # fmt: skip
        return [f.result() for f in futures]


def passed(results: Iterable[dict[str, Any]], max_kb_per_reset: float = MAX_KB_PER_RESET) -> bool:
    """True when no id had a violation or an exception and no memory probe grew faster than ``max_kb_per_reset``.

    A probe whose slope is NaN (no RSS on this platform) is not a failure.
    """
    for r in results:
        if r["violations"] or r["exceptions"]:
            return False
        memory = r.get("memory")
        if memory and memory["kb_per_reset"] > max_kb_per_reset:  # NaN compares False
            return False
    return True


def _fmt(value: float, spec: str = ".2f") -> str:
    return "n/a" if value is None or not math.isfinite(value) else format(value, spec)


def _kinds(results: list[dict[str, Any]]) -> list[str]:
    kinds = {key.partition("/")[2] for r in results for key in r["failures"]}
    return sorted(kinds)


def markdown(
    results: list[dict[str, Any]],
    command: str,
    machine: str,
    date: str,
    wall_s: float,
    workers: int,
    max_kb_per_reset: float = MAX_KB_PER_RESET,
) -> str:
    """The soak report (Markdown): how it was run, the per-id table, the conditions, the memory, any violation."""
    ok = passed(results, max_kb_per_reset)
    kinds = _kinds(results)
    lines = [
        "# Soak and fault run",
        "",
        "Generated by `baselines/soak.py` (issue #17 item 3); regenerate with the command below. Method: the",
        "module docstring of `baselines/soak.py`.",
        "",
        f"- command: `{command}`",
        f"- machine: {machine}",
        f"- date: {date}",
        f"- wall time: {wall_s:.0f} s ({wall_s / 60:.1f} min) with {workers} worker(s)",
        f"- result: **{'PASS' if ok else 'FAIL'}** (violations and exceptions: "
        f"{sum(r['violations'] for r in results)}; memory bound {max_kb_per_reset:g} kB per reset)",
        "",
        "Per id: `steps` env steps of the long run over `episodes` episodes cycling the conditions (nominal, each",
        "perturbation family at level 3, all four together) and the policies (uniform random, saturated corners",
        "held 1-60 steps, zero). `violations`: observations not in `observation_space` or not finite, non-finite",
        "rewards, unknown failure kinds, failures that do not terminate, exceptions. Failure columns: episodes",
        "that ended with that `info[\"failure\"]`. Memory: least-squares slope of the resident set size against",
        "the reset index over the probe's resets (one env, all families on, after a warm-up), and against the",
        "step count over the long run (RSS sampled every 1000 steps, the first tenth of the run not fitted; it",
        "includes the growth of the episodes' own resets).",
        "",
    ]
    header = ["id", "steps", "episodes", "violations", "exceptions", *(f"failure `{k}`" for k in kinds), "success",
              "truncated", "probe resets", "RSS start → end (MB)", "kB / reset", "kB / 1000 steps",
              "wall (s)"]  # fmt: skip
    table = []
    for r in results:
        mem = r["memory"] or {}
        ends = r["ends"]
        counts = [sum(v for k, v in r["failures"].items() if k.endswith("/" + kind)) for kind in kinds]
        rss = (f"{_fmt(mem.get('start_kb', math.nan) / 1024, '.1f')} → "
               f"{_fmt(mem.get('end_kb', math.nan) / 1024, '.1f')}")  # fmt: skip
        table.append([
            r["env_id"], r["steps"], r["episodes"], r["violations"], r["exceptions"], *counts, ends.get("success", 0),
            ends.get("truncated", 0), len(mem.get("rss_kb", [])), rss, _fmt(mem.get("kb_per_reset", math.nan), ".3f"),
            _fmt(r["kb_per_1000_steps"], ".2f"), f"{r['wall_s']['total']:.0f}",
        ])  # fmt: skip
    lines += [_numbers_table(header, table), "", *_condition_table(results, kinds), "",
              *_memory_lines(results, max_kb_per_reset), "", *_violation_lines(results)]  # fmt: skip
    return "\n".join(lines) + "\n"


def _condition_table(results: list[dict[str, Any]], kinds: list[str]) -> list[str]:
    """Steps, episodes and failures per condition, all ids summed."""
    header = ["condition", *(f"{p} steps / episodes" for p in POLICIES), *(f"failure `{k}`" for k in kinds)]
    table = []
    for name, _ in CONDITIONS:
        cells = []
        for p in POLICIES:
            s = sum(r["steps_by_cell"].get(f"{name}/{p}", 0) for r in results)
            e = sum(r["episodes_by_cell"].get(f"{name}/{p}", 0) for r in results)
            cells.append(f"{s} / {e}")
        fails = [sum(r["failures"].get(f"{name}/{k}", 0) for r in results) for k in kinds]
        table.append([name, *cells, *fails])
    return [
        "Per condition, all ids summed (steps / episodes per policy; failures: episodes):",
        "",
        _numbers_table(header, table),
    ]


def _numbers_table(header: list[str], rows: list[list[Any]]) -> str:
    """A table whose first column names the row and whose other columns are numbers (right-aligned)."""
    return md_table(header, rows, align=" " + "r" * (len(header) - 1))


def _memory_lines(results: list[dict[str, Any]], max_kb_per_reset: float) -> list[str]:
    """The memory verdict: the ids whose probe grew faster than the bound, or the line saying none did."""
    over = [r for r in results if r["memory"] and r["memory"]["kb_per_reset"] > max_kb_per_reset]
    fast = sorted({bool(r.get("pymunk_fast_path")) for r in results})
    path = {(True,): "the fast path", (False,): "the public fallback"}.get(tuple(fast), "both paths")
    lines = [f"Pymunk access: {path} of `shapeservo_gym.sim.pymunk_fast`."]
    if not over:
        return [*lines, f"No memory probe grew faster than {max_kb_per_reset:g} kB per reset."]
    names = ", ".join(f"{r['object']} ({r['memory']['kb_per_reset']:.2f})" for r in over)
    return [*lines, f"**Memory check failed**: kB per reset above {max_kb_per_reset:g} for {names}."]


def _violation_lines(results: list[dict[str, Any]]) -> list[str]:
    """The recorded violations and exceptions (first ones per id), or the line saying there were none."""
    bad = [r for r in results if r["violations"] or r["exceptions"]]
    if not bad:
        return ["No violation and no exception in any id."]
    lines = ["## Violations", ""]
    for r in bad:
        lines.append(f"- {r['env_id']}: {r['violations']} violation(s), {r['exceptions']} exception(s)")
        for ex in r["examples"]:
            lines.append(f"  - {ex}")
        for ex in r["exception_details"]:
            lines += [f"  - {ex['condition']}/{ex['policy']} episode {ex.get('episode')} {ex['phase']} step "
                      f"{ex['step']}: `{ex['error']}`", "", "    ```", *("    " + t for t in
                      ex["traceback"].rstrip().splitlines()), "    ```"]  # fmt: skip
    return lines


def plot_rss(results: list[dict[str, Any]], path: Path) -> None:
    """The RSS figure: growth over the probe's resets (left) and over the long run's steps (right), per id."""
    from baselines.reporting import subplots

    fig, (ax1, ax2) = subplots(1, 2, figsize=(10.0, 3.6))
    for r in results:
        mem = r["memory"]
        if mem and mem["rss_kb"]:
            rss = np.asarray(mem["rss_kb"])
            ax1.plot(np.arange(len(rss)), (rss - rss[0]) / 1024.0, lw=1.0,
                     label=f"{r['object']} ({_fmt(mem['kb_per_reset'], '.3f')} kB/reset)")  # fmt: skip
        steps, rss = np.asarray(r["rss_steps"]), np.asarray(r["rss_steps_kb"])
        if len(rss):
            ax2.plot(steps / 1000.0, (rss - rss[0]) / 1024.0, lw=1.0,
                     label=f"{r['object']} ({_fmt(r['kb_per_1000_steps'], '.2f')} kB/1000 steps)")  # fmt: skip
    ax1.set(xlabel=f"reset (after {WARMUP_RESETS} warm-up resets)", ylabel="RSS - first sample (MB)",
            title="memory probe: RSS per reset")  # fmt: skip
    ax2.set(xlabel="env steps (thousands)", ylabel="RSS - start (MB)", title="long run: RSS per step")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


__all__ = [
    "CONDITIONS",
    "FAILURE_KINDS",
    "POLICIES",
    "ActionSource",
    "check_observation",
    "check_step",
    "long_run",
    "markdown",
    "memory_probe",
    "passed",
    "plot_rss",
    "rss_kb",
    "run_soak",
    "slope",
    "soak_object",
]

"""Print what this installation offers: env ids and their spaces, feature sets, policies and package versions.

    shapeservo info
    shapeservo info --json            # the same, machine-readable

Needs only the core dependencies; optional packages are listed as "not installed" when missing.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import inspect
import json
from collections.abc import Mapping
from typing import Any

import gymnasium as gym

import shapeservo_gym
from baselines.cli import options

#: Distributions whose versions ``info`` prints: the core dependencies, then the optional ones (by extra).
PACKAGES = (
    "numpy", "gymnasium", "pymunk", "opencv-python-headless",
    "matplotlib", "tqdm", "scikit-learn",  # eval
    "stable-baselines3", "sb3-contrib", "torch", "tensorboard",  # rl
    "rl_zoo3",  # zoo
    "minari", "h5py",  # data
    "pygame",  # render
    "moviepy",  # video
)

#: Where a feature-set registry may live, in order: (module, attribute).
_FEATURE_REGISTRIES = (
    ("shapeservo_gym.feature_sets", "FEATURE_SETS"),
    ("shapeservo_gym.features", "FEATURE_SETS"),
    ("shapeservo_gym.envs.observation", "FEATURE_SETS"),
)


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def _summary(value: Any) -> str:
    if isinstance(value, str):
        return value
    for attr in ("description", "summary"):
        text = getattr(value, attr, None)
        if isinstance(text, str) and text:
            return text
    doc = inspect.getdoc(value) if callable(value) else None  # a factory (a class): its docstring's first line
    return doc.strip().splitlines()[0] if doc and doc.strip() else ""


def feature_sets() -> dict[str, str]:
    """The registered feature sets, name -> a short description ("" where the registry gives none).

    Read defensively from the first registry found (:data:`shapeservo_gym.feature_sets.FEATURE_SETS`, re-exported
    by :mod:`shapeservo_gym.envs.observation`): a mapping (name -> description or factory) or a sequence of names.
    """
    for module_name, attr in _FEATURE_REGISTRIES:
        try:
            registry = getattr(importlib.import_module(module_name), attr, None)
        except ImportError:
            continue
        if isinstance(registry, Mapping):
            return {str(name): _summary(value) for name, value in registry.items()}
        if isinstance(registry, (list, tuple, set, frozenset)):
            return {str(name): "" for name in registry}
    return {}


def _space(space: gym.Space) -> Any:
    if isinstance(space, gym.spaces.Dict):
        return {key: _space(sub) for key, sub in space.spaces.items()}
    shape = getattr(space, "shape", None)
    return f"{type(space).__name__}{tuple(shape) if shape is not None else ''} {getattr(space, 'dtype', '')}".strip()


def collect() -> dict[str, Any]:
    """Everything ``info`` prints, as a JSON-able dict."""
    from baselines.benchmarking import machine_description

    envs = {}
    for env_id in shapeservo_gym.ENV_IDS:
        env = gym.make(env_id)
        try:
            envs[env_id] = {
                "object": shapeservo_gym.object_name(env_id),
                "max_episode_steps": env.spec.max_episode_steps if env.spec else None,
                "observation_space": _space(env.observation_space),
                "action_space": _space(env.action_space),
            }
        finally:
            env.close()
    sets = feature_sets()
    goal_dims: dict[str, Any] = {}
    for name in sets:
        try:
            env = gym.make(shapeservo_gym.ENV_IDS[0], features=name)
        except Exception as exc:  # a registry being changed must not break `info`
            goal_dims[name] = f"not constructible: {exc}"
            continue
        space = env.observation_space
        goal_dims[name] = int(space["achieved_goal"].shape[0]) if isinstance(space, gym.spaces.Dict) else None
        env.close()
    policies: dict[str, list[str]] = {}
    for key, module_name, attr in (
        ("controllers", "baselines.controllers", "CONTROLLERS"),
        ("oracles", "baselines.controllers.oracles", "ORACLES"),
    ):
        try:
            policies[key] = list(getattr(importlib.import_module(module_name), attr))
        except (ImportError, AttributeError):
            policies[key] = []
    return {
        "version": shapeservo_gym.__version__,
        "machine": machine_description(),
        "packages": {name: _version(name) for name in PACKAGES},
        "envs": envs,
        "feature_sets": {name: {"description": sets[name], "goal_dim": goal_dims[name]} for name in sets},
        **policies,
    }


def render(data: dict[str, Any]) -> str:
    """The text of ``shapeservo info``."""
    lines = [f"shapeservo-gym {data['version']}", f"machine: {data['machine']}", "", "packages:"]
    lines += [f"  {name:24s} {version or 'not installed'}" for name, version in data["packages"].items()]
    lines += ["", f"environments ({len(data['envs'])}; gym.make(id), max_episode_steps):"]
    for env_id, env in data["envs"].items():
        lines.append(f"  {env_id:34s} {env['max_episode_steps']}")
    first = next(iter(data["envs"].values()), None)
    if first is not None:
        lines += ["", "spaces (the same for every id, default features):"]
        obs = first["observation_space"]
        if isinstance(obs, dict):
            lines.append("  observation: Dict(" + ", ".join(f"{k}: {v}" for k, v in obs.items()) + ")")
        else:
            lines.append(f"  observation: {obs}")
        lines.append(f"  action:      {first['action_space']}")
        if any(env["observation_space"] != obs or env["action_space"] != first["action_space"]
               for env in data["envs"].values()):
            lines[-2] = lines[-2].replace("the same for every id", "of the first id; they differ per id")
    lines += ["", "feature sets (gym.make(id, features=name)):"]
    for name, entry in data["feature_sets"].items():
        dim = entry["goal_dim"]
        dim_text = f"goal dim {dim}" if isinstance(dim, int) else str(dim)
        desc = f": {entry['description']}" if entry["description"] else ""
        lines.append(f"  {name:24s} {dim_text}{desc}")
    if not data["feature_sets"]:
        lines.append("  (no feature-set registry found)")
    lines += ["", f"controllers: {', '.join(data['controllers'])}", f"oracles:     {', '.join(data['oracles'])}"]
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo info``."""
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Print the information."""
    data = collect()
    print(json.dumps(data, indent=2) if args.json else render(data))

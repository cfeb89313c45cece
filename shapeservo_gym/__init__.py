"""shapeservo-gym: contour-moment shape servoing of composite rigid-deformable objects.

Importing the package registers the six environments with Gymnasium::

    >>> import gymnasium as gym
    >>> import shapeservo_gym
    >>> len(shapeservo_gym.ENV_IDS)
    6
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Object names, in the paper's order (Fig. 18, Exp1-Exp6).
OBJECT_NAMES: tuple[str, ...] = (
    "ElasticCable",
    "LinearSponge",
    "PlasticFolder",
    "NHBeam",
    "ArticulatedWallet",
    "RigidBox",
)

#: Episode length at registration (control steps of 1/30 s, i.e. 15 s).
MAX_EPISODE_STEPS: int = 450

#: The registered environment ids, one per object.
ENV_IDS: tuple[str, ...] = tuple(f"ShapeServo/{name}-v1" for name in OBJECT_NAMES)

for _name, _env_id in zip(OBJECT_NAMES, ENV_IDS):
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="shapeservo_gym.envs.shape_servo_env:ShapeServoEnv",
            vector_entry_point="shapeservo_gym.vector:ShapeServoVectorEnv",
            kwargs={"object_name": _name},
            max_episode_steps=MAX_EPISODE_STEPS,
        )


def resolve_env_id(env: str) -> str:
    """``"ElasticCable"`` or ``"ShapeServo/ElasticCable-v1"`` -> the registered id.

    Raises:
        TypeError: ``env`` is not a str.
        ValueError: ``env`` is neither an object name nor a registered id (the message lists them).
    """
    if not isinstance(env, str):
        raise TypeError(f"env must be a str (an object name or an env id), got {type(env).__name__} {env!r}")
    if env in ENV_IDS:
        return env
    if env in OBJECT_NAMES:
        return ENV_IDS[OBJECT_NAMES.index(env)]
    raise ValueError(
        f"env must be an object name or an env id: unknown environment {env!r}; known: {', '.join(OBJECT_NAMES)} "
        f"(or the full ids {', '.join(ENV_IDS)})"
    )


def object_name(env: str) -> str:
    """The object name of an id or name: ``"ShapeServo/ElasticCable-v1"`` -> ``"ElasticCable"``.

    Raises:
        TypeError, ValueError: as :func:`resolve_env_id`.
    """
    return OBJECT_NAMES[ENV_IDS.index(resolve_env_id(env))]


__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "OBJECT_NAMES", "__version__", "object_name", "resolve_env_id"]

"""Vector envs: the project's shared-memory :class:`ShapeServoVectorEnv`, and a faster worker for Gymnasium's.

``gym.make_vec("ShapeServo/ElasticCable-v1", num_envs=2)`` builds a :class:`ShapeServoVectorEnv` (the ids
register it as their ``vector_entry_point``); ``vectorization_mode="sync"`` / ``"async"`` give Gymnasium's
own vector envs, whose async worker :func:`pinned_async_worker` replaces when asked.
"""

from shapeservo_gym.vector.shape_servo_vector_env import ShapeServoVectorEnv
from shapeservo_gym.vector.workers import SPIN_S, PipeWaiter, make_worker, pin_to_core, pinned_async_worker

__all__ = ["SPIN_S", "PipeWaiter", "ShapeServoVectorEnv", "make_worker", "pin_to_core", "pinned_async_worker"]

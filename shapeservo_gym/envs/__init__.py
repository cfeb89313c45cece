"""The Gymnasium environment: composes scene, camera/contour, features and task."""

from shapeservo_gym.envs.shape_servo_env import ShapeServoEnv

__all__ = ["ShapeServoEnv"]

"""Physics: the only package that imports Pymunk. :class:`Scene` is the entry point."""

from shapeservo_gym.sim.scene import Scene

__all__ = ["Scene"]

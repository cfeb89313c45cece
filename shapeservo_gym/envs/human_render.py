"""A pygame window for ``render_mode="human"`` (pygame is imported lazily, only here)."""

from __future__ import annotations

import numpy as np


class HumanRenderer:
    """Shows RGB frames in a window at a fixed frame rate."""

    def __init__(self, size: tuple[int, int], fps: int) -> None:
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the optional extra
            raise ImportError('render_mode="human" needs pygame: pip install "shapeservo-gym[render]"') from exc
        self._pygame = pygame
        pygame.display.init()  # the display only: no mixer (ALSA errors on headless machines)
        self._screen = pygame.display.set_mode(size)
        pygame.display.set_caption("shapeservo-gym")
        self._clock = pygame.time.Clock()
        self._fps = fps

    def show(self, frame: np.ndarray) -> None:
        """Blit an (H, W, 3) uint8 frame and keep the window responsive."""
        pygame = self._pygame
        pygame.event.pump()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self._screen.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        """Close the window."""
        self._pygame.display.quit()

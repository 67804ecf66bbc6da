"""The window of ``render_mode="human"``: frames shown with pygame, paced to real time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .render import render_grid

__all__ = ["HumanWindow"]


class HumanWindow:
    """A pygame window showing one frame, or a grid of frames, ``fps`` times per second.

    Raises ``gymnasium.error.DependencyNotInstalled`` without pygame, and ``RuntimeError`` where
    no window can be opened (``SDL_VIDEODRIVER=dummy`` draws off-screen).
    """

    def __init__(self, fps: float) -> None:
        try:
            import pygame
        except ImportError as e:
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                'render_mode="human" needs pygame: pip install "usr-gym[env]"'
            ) from e
        self._pg = pygame
        self.fps = float(fps)
        pygame.display.init()  # the display only (no audio)
        pygame.display.set_caption("usr_gym/PathFollowing-v0")
        self._screen: object | None = None
        self._clock = pygame.time.Clock()
        self.frames_shown = 0

    def show(self, frames: Sequence[np.ndarray]) -> None:
        """Show ``frames`` (one ``(H, W, 3)`` uint8 array per env, tiled), then wait so that
        successive calls are ``1 / fps`` s apart."""
        pg = self._pg
        img = (
            frames[0] if len(frames) == 1 else render_grid(frames, int(np.ceil(len(frames) ** 0.5)))
        )
        h, w = img.shape[:2]
        if self._screen is None or self._screen.get_size() != (w, h):  # type: ignore[attr-defined]
            try:
                self._screen = pg.display.set_mode((w, h))
            except pg.error as e:
                raise RuntimeError(
                    f'render_mode="human" could not open a window ({e}); without a display, '
                    "set SDL_VIDEODRIVER=dummy to draw off-screen or use render_mode='rgb_array'"
                ) from e
        pg.event.pump()
        surf = pg.surfarray.make_surface(np.ascontiguousarray(img.transpose(1, 0, 2)))
        self._screen.blit(surf, (0, 0))  # type: ignore[attr-defined]
        pg.display.flip()
        self._clock.tick(self.fps)
        self.frames_shown += 1

    def close(self) -> None:
        """Close the window."""
        self._pg.display.quit()

"""The cabinet's window: pygame's display with an OpenGL 3.3 core context that moderngl draws
into (the ``[display]`` settings: size, fullscreen, vsync, which screen).

A driver that cannot wait for the screen's refresh (a virtual X server, some drivers) gets a
window without vsync and says so in :attr:`Window.notes`, rather than no window at all.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import moderngl
import numpy as np

from clonemotion.errors import DisplayError
from clonemotion.render.gl import window_context

TITLE = "CloneMotion"
# SDL's drivers that show nothing: it falls back on them when there is no screen.
HIDDEN_DRIVERS = ("offscreen", "dummy")


def _pygame():
    import pygame

    return pygame


class Window:
    """An open game window; :meth:`close` gives the screen back."""

    def __init__(self, width: int, height: int, *, fullscreen: bool = False,
                 vsync: bool = True, screen: int = 0) -> None:
        pygame = _pygame()
        self.notes: list[str] = []
        try:
            pygame.display.init()
        except pygame.error as error:
            raise DisplayError(f"no display to open the game's window on ({error}): run it on "
                               "the cabinet's screen (DISPLAY set), or offscreen with "
                               "`clonemotion replay --frames`") from None
        driver = pygame.display.get_driver()
        if driver in HIDDEN_DRIVERS and os.environ.get("SDL_VIDEODRIVER") != driver:
            pygame.display.quit()
            raise DisplayError("no screen to open the game's window on (no DISPLAY or "
                               "WAYLAND_DISPLAY; SDL would draw where nobody sees it): run it "
                               "on the cabinet's screen, or offscreen with `clonemotion replay "
                               "--frames`")
        screens = pygame.display.get_num_displays()
        if not 0 <= screen < screens:
            pygame.display.quit()
            raise DisplayError(f"display.screen = {screen}, but this machine has {screens} "
                               f"screen{'s' if screens != 1 else ''} (0 is the first): set "
                               "display.screen in config.toml")
        for attribute, value in ((pygame.GL_CONTEXT_MAJOR_VERSION, 3),
                                 (pygame.GL_CONTEXT_MINOR_VERSION, 3),
                                 (pygame.GL_CONTEXT_PROFILE_MASK,
                                  pygame.GL_CONTEXT_PROFILE_CORE),
                                 (pygame.GL_DOUBLEBUFFER, 1), (pygame.GL_DEPTH_SIZE, 24)):
            pygame.display.gl_set_attribute(attribute, value)
        flags = pygame.OPENGL | pygame.DOUBLEBUF | (pygame.FULLSCREEN if fullscreen else 0)
        size = (0, 0) if fullscreen else (width, height)
        pygame.display.set_caption(TITLE)
        try:
            self.surface = self._open(size, flags, vsync, screen)
        except pygame.error as error:
            pygame.display.quit()
            raise DisplayError(f"cannot open a {width}x{height} OpenGL window ({error}): check "
                               "the graphics driver (`clonemotion doctor`) or lower "
                               "display.width and display.height; without a window, `clonemotion "
                               "play --headless --script FILE` runs the cabinet") from None
        self.width, self.height = self.surface.get_size()
        try:
            self.ctx: moderngl.Context = window_context()
        except DisplayError:
            pygame.display.quit()
            raise
        pygame.mouse.set_visible(not fullscreen)

    def _open(self, size: tuple[int, int], flags: int, vsync: bool, screen: int) -> Any:
        pygame = _pygame()
        if vsync:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                try:
                    return pygame.display.set_mode(size, flags, vsync=1, display=screen)
                except (Warning, pygame.error) as error:
                    self.notes.append(f"vsync is not available here ({error}): frames are "
                                      "not tied to the screen's refresh")
        return pygame.display.set_mode(size, flags, display=screen)

    @classmethod
    def from_config(cls, config: Any) -> Window:
        return cls(config["display.width"], config["display.height"],
                   fullscreen=config["display.fullscreen"], vsync=config["display.vsync"],
                   screen=config["display.screen"])

    def flip(self) -> None:
        """Show the frame drawn (waits for the refresh when vsync is on)."""
        _pygame().display.flip()

    def screenshot(self) -> np.ndarray:
        """The picture drawn into the back buffer, ``(height, width, 3)`` uint8 RGB, top row
        first (call before :meth:`flip`)."""
        data = self.ctx.screen.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(self.height, self.width, 3)[::-1].copy()

    def close(self) -> None:
        self.ctx.release()
        _pygame().display.quit()

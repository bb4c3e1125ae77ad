"""One picture of the game: the 3D scene, then the 2D overlays (the HUD) over it, into the
window's screen or any framebuffer. The same code draws the window and the offscreen frames.

Overlays draw in pixels over what is there (blending on, no clear); the Renderer owns them
from construction and releases them with itself.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import moderngl

from clonemotion.render.scene import Scene
from clonemotion.render.view import FrameView

BACKGROUND = (0.055, 0.06, 0.11)


class Overlay(Protocol):
    """A 2D layer drawn over the scene (the HUD): into the bound framebuffer, blended, no
    clear."""

    def draw(self, view: FrameView, width: int, height: int) -> None: ...

    def release(self) -> None: ...


class Renderer:
    """Draws a :class:`FrameView`: clear, the :class:`Scene`, each overlay in order."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int,
                 overlays: Iterable[Overlay] = ()) -> None:
        self.ctx = ctx
        self.width, self.height = int(width), int(height)
        self.scene = Scene(ctx)
        self.overlays = tuple(overlays)

    def resize(self, width: int, height: int) -> None:
        """A new picture size (the window was resized)."""
        self.width, self.height = int(width), int(height)

    def draw(self, view: FrameView, fbo: moderngl.Framebuffer | None = None) -> None:
        """Draw ``view`` into ``fbo`` (the window's screen when None)."""
        target = fbo if fbo is not None else self.ctx.screen
        target.use()
        target.viewport = (0, 0, self.width, self.height)
        target.color_mask = (True, True, True, True)
        target.depth_mask = True
        target.clear(*BACKGROUND, 1.0, depth=1.0)
        self.scene.draw(view, self.width, self.height)
        for overlay in self.overlays:
            self.ctx.enable(moderngl.BLEND)
            self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            self.ctx.disable(moderngl.DEPTH_TEST)
            overlay.draw(view, self.width, self.height)

    def release(self) -> None:
        """Free the scene and the overlays."""
        self.scene.release()
        for overlay in self.overlays:
            overlay.release()
        self.overlays = ()

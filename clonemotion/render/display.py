"""The game's picture put together: the 3D scene with the HUD over it, for the window and for
offscreen frames alike (one place decides what a picture holds)."""

from __future__ import annotations

from typing import Any

import moderngl


def overlays(ctx: moderngl.Context) -> list[Any]:
    """What is drawn over the scene: the HUD and the screens' text."""
    from clonemotion.render.screens import Hud

    return [Hud(ctx)]


def window_renderer(window: Any) -> Any:
    """The renderer drawing into an open :class:`~clonemotion.render.window.Window`."""
    from clonemotion.render.renderer import Renderer

    return Renderer(window.ctx, window.width, window.height, overlays=overlays(window.ctx))


def offscreen(width: int, height: int) -> Any:
    """An offscreen renderer of pictures ``width`` x ``height`` (EGL, no window)."""
    from clonemotion.render.offscreen import Offscreen

    return Offscreen(width, height, overlays=overlays)

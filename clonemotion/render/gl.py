"""OpenGL contexts for the renderers: a standalone one (EGL, no window: offscreen frames, tests,
CI on Mesa's software renderer) and the one of a pygame OpenGL window. Both give the same
``moderngl.Context``, so the same scene code draws into either.

GL version: 3.3 core is what the shaders need (``#version 330``); llvmpipe gives 4.5.
"""

from __future__ import annotations

import moderngl

from clonemotion.errors import DisplayError

GL_VERSION = 330


def _check(ctx: moderngl.Context, where: str) -> moderngl.Context:
    if ctx.version_code < GL_VERSION:
        renderer = ctx.info.get("GL_RENDERER", "?")
        ctx.release()
        raise DisplayError(f"{where}: OpenGL {ctx.version_code / 100:.1f} on {renderer}; the "
                           f"game needs 3.3 or later: update the graphics driver (Mesa 17 or "
                           f"later has it in software)")
    return ctx


def standalone_context() -> moderngl.Context:
    """A context without a window (EGL): what offscreen rendering and the tests draw with."""
    try:
        ctx = moderngl.create_standalone_context(require=GL_VERSION, backend="egl")
    except Exception as error:  # moderngl/glcontext raise bare Exceptions
        raise DisplayError(f"cannot make an offscreen OpenGL context through EGL ({error}): "
                           "install Mesa's EGL (libegl1 and libgl1-mesa-dri on Debian or "
                           "Ubuntu) or a GPU driver with EGL") from error
    return _check(ctx, "offscreen OpenGL context")


def window_context() -> moderngl.Context:
    """The context of the pygame window opened with ``pygame.OPENGL`` (call after
    ``pygame.display.set_mode``)."""
    try:
        ctx = moderngl.create_context(require=GL_VERSION)
    except Exception as error:
        raise DisplayError(f"the window has no usable OpenGL context ({error}): update the "
                           "graphics driver, or run offscreen (clonemotion replay --frames)"
                           ) from error
    return _check(ctx, "window OpenGL context")


def framebuffer(ctx: moderngl.Context, width: int, height: int,
                samples: int = 0) -> moderngl.Framebuffer:
    """An RGBA8 colour + depth framebuffer of ``width`` x ``height`` pixels (``samples`` > 0:
    multisampled; resolve with :func:`resolve` before reading)."""
    colour = ctx.renderbuffer((width, height), 4, samples=samples)
    depth = ctx.depth_renderbuffer((width, height), samples=samples)
    return ctx.framebuffer(color_attachments=[colour], depth_attachment=depth)


def release_framebuffer(fbo: moderngl.Framebuffer) -> None:
    """Release a framebuffer made by :func:`framebuffer` and its attachments."""
    for attachment in (*fbo.color_attachments, fbo.depth_attachment):
        if attachment is not None:
            attachment.release()
    fbo.release()


def doctor_lines() -> list[str]:
    """What ``clonemotion doctor`` says about the picture: the OpenGL the offscreen path gets
    (its renderer and version, or what is wrong), and whether there is a screen for a window."""
    import os

    try:
        ctx = standalone_context()
    except DisplayError as error:
        lines = [f"display: offscreen OpenGL: {error}"]
    else:
        info = ctx.info
        lines = [f"display: offscreen OpenGL {ctx.version_code / 100:.1f} on "
                 f"{info.get('GL_RENDERER', '?')} ({info.get('GL_VENDOR', '?')})"]
        ctx.release()
    screen = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
    lines.append(f"display: a window can open on {screen}" if screen else
                 "display: no screen (DISPLAY and WAYLAND_DISPLAY unset): `clonemotion play` "
                 "needs one; offscreen rendering (replay --frames) works without")
    return lines

"""The OpenGL contexts: offscreen through EGL (what CI and replay --frames draw with), the
errors when there is none, and what the doctor says about the picture."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from clonemotion.errors import DisplayError
from clonemotion.render import gl


def test_an_offscreen_context_draws_into_a_framebuffer_that_reads_back():
    ctx = gl.standalone_context()
    try:
        assert ctx.version_code >= gl.GL_VERSION
        fbo = gl.framebuffer(ctx, 8, 4)
        fbo.use()
        fbo.clear(0.0, 1.0, 0.0, 1.0)
        picture = np.frombuffer(fbo.read(components=3), np.uint8).reshape(4, 8, 3)
        assert (picture == (0, 255, 0)).all()
        attachments = (*fbo.color_attachments, fbo.depth_attachment)
        gl.release_framebuffer(fbo)
        # released: moderngl swaps a released object's handle for an InvalidObject
        assert all(type(part.mglo).__name__ == "InvalidObject" for part in attachments)
    finally:
        ctx.release()


def test_no_egl_is_a_display_error_saying_what_to_install(monkeypatch):
    def no_egl(**options):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(DisplayError, match="libegl1"):
        gl.standalone_context()
    lines = gl.doctor_lines()
    assert lines[0].startswith("display: offscreen OpenGL: cannot make an offscreen")


def test_the_doctor_names_the_renderer_and_whether_a_window_can_open(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    lines = gl.doctor_lines()
    assert lines[0].startswith("display: offscreen OpenGL ") and " on " in lines[0]
    assert "no screen" in lines[1]
    monkeypatch.setenv("DISPLAY", ":5")
    assert gl.doctor_lines()[1] == "display: a window can open on :5"

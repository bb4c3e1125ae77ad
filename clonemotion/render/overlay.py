"""The 2D layer: rectangles, lines, discs and text in pixel coordinates, batched into persistent
vertex buffers and drawn in three calls, over whatever the framebuffer holds (alpha blending on,
depth test and face culling off, nothing cleared).

Conventions: pixels of the picture being drawn, origin at the top left, x to the right, y down;
colours are straight-alpha RGBA, 0..1 floats.

Order: opaque backdrops first (whole screens' panels, drawn without blending: on llvmpipe a
blended pixel costs about twice an opaque one), then three layers, each in the order its shapes
were added: plain shapes (rectangles: panels, bars, outlines), then soft-edged ones (lines,
curves, discs, rings), then text. A HUD puts text
over shapes and marks over panels, never a panel over text, so the layers lose nothing; in
exchange each layer has its own minimal shader. On llvmpipe (software GL, where the cabinet's
budget is counted) a pixel's cost is its shader's: one shader with a branch per kind of shape
cost four times a plain one on every pixel of every panel.

Cost: what is added is kept as Python tuples (rectangles, texts) or numpy blocks (lines, discs)
and turned into vertices with a few array operations at :meth:`Overlay.flush`; the vertex
buffers and arrays are made once and only grow (doubling) when a frame needs more, so a frame
allocates nothing on the GPU.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import moderngl
import numpy as np

from clonemotion.errors import DisplayError
from clonemotion.render.text import ASSETS, TextImage

SHADERS = ASSETS / "shaders"
INITIAL_VERTICES = 4096
Colour = tuple[float, float, float, float]

# Per-vertex floats of each layer: plain x, y, rgba; soft x, y, edge (2), rgba; text x, y,
# u, v, layer, rgba.
_LAYERS = {"plain": ("2f 4f", ("in_position", "in_colour"), 6),
           "soft": ("2f 2f 4f", ("in_position", "in_edge", "in_colour"), 8),
           "text": ("2f 3f 4f", ("in_position", "in_uv", "in_colour"), 9)}
# The six vertices of a quad (two triangles) from its (x0, y0, x1, y1) columns, and from its
# (u0, v0, u1, v1) columns (4..7) for text.
_X, _Y = [0, 2, 2, 0, 2, 0], [1, 1, 3, 1, 3, 3]
_U, _V = [4, 6, 6, 4, 6, 4], [5, 5, 7, 5, 7, 7]
_CORNERS = np.array([0, 1, 2, 0, 2, 3])


def shader_source(name: str) -> str:
    """A shader's text from ``assets/shaders``; a missing one says what to do."""
    path = SHADERS / name
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DisplayError(f"{path}: the display's shader cannot be read ({error}): restore "
                           f"assets/shaders from the repository (git checkout -- assets/shaders)"
                           ) from None


class _Layer:
    """One kind of shape: its program, its growing vertex buffer and vertex array."""

    def __init__(self, ctx: moderngl.Context, name: str, vertices: int) -> None:
        layout, attributes, self.floats = _LAYERS[name]
        vertex, fragment = f"overlay_{name}_vertex.glsl", f"overlay_{name}_fragment.glsl"
        try:
            self.program = ctx.program(vertex_shader=shader_source(vertex),
                                       fragment_shader=shader_source(fragment))
        except moderngl.Error as error:
            raise DisplayError(f"{SHADERS / vertex} and {fragment} do not compile on "
                               f"{ctx.info.get('GL_RENDERER', '?')} ({error}): restore them "
                               f"from the repository") from None
        self.size = self.program["u_size"]
        self.capacity = vertices
        self.vbo = ctx.buffer(reserve=self.capacity * self.floats * 4, dynamic=True)
        self.vao = ctx.vertex_array(self.program, [(self.vbo, layout, *attributes)])

    def draw(self, vertices: np.ndarray, width: int, height: int,
             count: int | None = None) -> None:
        """Upload the vertices and draw the first ``count`` of them (all by default)."""
        total = len(vertices)
        if total > self.capacity:
            while self.capacity < total:
                self.capacity *= 2
            self.vbo.orphan(self.capacity * self.floats * 4)
        self.vbo.write(vertices)
        self.size.value = (float(width), float(height))
        self.vao.render(moderngl.TRIANGLES, vertices=total if count is None else count)

    def draw_rest(self, first: int, total: int) -> None:
        """Draw the uploaded vertices from ``first`` on."""
        if total > first:
            self.vao.render(moderngl.TRIANGLES, vertices=total - first, first=first)

    def release(self) -> None:
        for thing in (self.vao, self.vbo, self.program):
            thing.release()


class Overlay:
    """A batch of 2D shapes for one picture: ``begin``, add shapes, ``flush``. ``atlas`` is the
    texture array the texts' images come from (:attr:`TextCache.atlas`)."""

    def __init__(self, ctx: moderngl.Context, atlas: moderngl.TextureArray | None = None,
                 initial_vertices: int = INITIAL_VERTICES) -> None:
        self.ctx = ctx
        self.atlas = atlas
        self._layers = {name: _Layer(ctx, name, initial_vertices) for name in _LAYERS}
        self._layers["text"].program["u_atlas"].value = 0
        self._backdrops: list[tuple] = []
        self._plain: list[tuple] = []
        self._soft: list[np.ndarray] = []
        self._texts: list[tuple] = []
        self.width = self.height = 1
        self.draw_calls = 0
        self.vertices = 0

    # -- a frame ----------------------------------------------------------------------------

    def begin(self, width: int, height: int) -> None:
        """Start a picture of ``width`` x ``height`` pixels (what was added before is dropped)."""
        self.width, self.height = max(int(width), 1), max(int(height), 1)
        self._backdrops, self._plain, self._soft, self._texts = [], [], [], []

    def backdrop(self, x: float, y: float, w: float, h: float,
                 colour: tuple[float, float, float]) -> None:
        """An opaque rectangle under everything else of the picture (hiding what is there)."""
        if w > 0 and h > 0:
            self._backdrops.append((x, y, x + w, y + h, *colour[:3], 1.0))

    def rect(self, x: float, y: float, w: float, h: float, colour: Colour) -> None:
        """A filled rectangle from its top left corner."""
        if w > 0 and h > 0 and colour[3] > 0:
            self._plain.append((x, y, x + w, y + h, *colour))

    def outline(self, x: float, y: float, w: float, h: float, colour: Colour,
                thickness: float = 1.0) -> None:
        """A rectangle's border, ``thickness`` pixels inside its edges."""
        t = min(thickness, w / 2, h / 2)
        self.rect(x, y, w, t, colour)
        self.rect(x, y + h - t, w, t, colour)
        self.rect(x, y + t, t, h - 2 * t, colour)
        self.rect(x + w - t, y + t, t, h - 2 * t, colour)

    def text(self, image: TextImage, x: float, y: float,
             colour: Colour = (1.0, 1.0, 1.0, 1.0)) -> None:
        """A string's image (from the atlas) with its box's top left at ``(x, y)``, put on
        whole pixels, its colour times ``colour`` (the alpha fades it). Where the image is in
        the atlas is read at :meth:`flush`."""
        if colour[3] > 0:
            self._texts.append((round(x), round(y), image, colour))

    def polyline(self, points: np.ndarray | Sequence, colour: Colour,
                 width: float = 2.0) -> None:
        """A line through ``(n, 2)`` points, ``width`` pixels wide with soft edges; a point with
        a NaN breaks it (the segments on either side are drawn, none across)."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 2)
        if len(points) < 2 or colour[3] <= 0:
            return
        start, end = points[:-1], points[1:]
        along = end - start
        length = np.hypot(along[:, 0], along[:, 1])
        keep = np.isfinite(length) & (length > 1e-6)  # NaN ends and repeated points
        start, end, along, length = start[keep], end[keep], along[keep], length[keep]
        if not len(start):
            return
        half = 0.5 * float(width)
        reach = half + 0.5  # half a pixel more for the soft edge
        along /= length[:, None]
        normal = np.stack([-along[:, 1], along[:, 0]], axis=1) * reach
        start = start - along * half  # square caps close the joins
        end = end + along * half
        corners = np.stack([start + normal, end + normal, end - normal, start - normal], axis=1)
        self._add_soft(corners, np.array([reach, reach, -reach, -reach], dtype=np.float32), half,
                       colour)

    def line(self, x0: float, y0: float, x1: float, y1: float, colour: Colour,
             width: float = 2.0) -> None:
        self.polyline(((x0, y0), (x1, y1)), colour, width)

    def disc(self, cx: float, cy: float, radius: float, colour: Colour) -> None:
        """A filled circle with a soft edge."""
        if radius <= 0 or colour[3] <= 0:
            return
        corners, edge = _disc_template(_segments(radius))
        rim = radius + 0.5
        vertices = np.empty((len(corners), 8), dtype=np.float32)
        vertices[:, 0:2] = corners * rim + (cx, cy)
        vertices[:, 2] = edge * rim
        vertices[:, 3] = radius
        vertices[:, 4:8] = colour
        self._soft.append(vertices)

    def ring(self, cx: float, cy: float, radius: float, colour: Colour,
             width: float = 2.0) -> None:
        """A circle's outline."""
        angles = np.linspace(0.0, 2.0 * np.pi, _segments(radius) + 1)
        self.polyline(np.stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)],
                               axis=1), colour, width)

    def _add_soft(self, corners: np.ndarray, across: np.ndarray, edge: float,
                  colour: Colour) -> None:
        """Quads ``(n, 4, 2)`` with a soft edge: ``across`` is each corner's distance from the
        shape's centre line (or centre), ``edge`` where the edge is."""
        vertices = np.empty((len(corners), 6, 8), dtype=np.float32)
        vertices[:, :, 0:2] = corners[:, _CORNERS]
        vertices[:, :, 2] = across[_CORNERS]
        vertices[:, :, 3] = edge
        vertices[:, :, 4:8] = colour
        self._soft.append(vertices.reshape(-1, 8))

    # -- drawing ----------------------------------------------------------------------------

    def flush(self) -> None:
        """Draw everything added since :meth:`begin` into the bound framebuffer."""
        batches = []
        backdrops = len(self._backdrops)  # the first plain quads, drawn without blending
        if self._plain or backdrops:
            quads = np.array(self._backdrops + self._plain, dtype=np.float32)
            vertices = np.empty((len(quads), 6, 6), dtype=np.float32)
            vertices[:, :, 0] = quads[:, _X]
            vertices[:, :, 1] = quads[:, _Y]
            vertices[:, :, 2:6] = quads[:, None, 4:8]
            batches.append(("plain", vertices.reshape(-1, 6)))
        if self._soft:
            batches.append(("soft", np.concatenate(self._soft) if len(self._soft) > 1
                            else self._soft[0]))
        if self._texts and self.atlas is not None:
            # The images are read now: the cache may have moved one since it was added.
            quads = np.array([(x + image.left, y + image.top, x + image.left + image.ink_w,
                               y + image.top + image.ink_h, image.u0, image.v0, image.u1,
                               image.v1, image.page, *colour)
                              for x, y, image, colour in self._texts], dtype=np.float32)
            vertices = np.empty((len(quads), 6, 9), dtype=np.float32)
            vertices[:, :, 0] = quads[:, _X]
            vertices[:, :, 1] = quads[:, _Y]
            vertices[:, :, 2] = quads[:, _U]
            vertices[:, :, 3] = quads[:, _V]
            vertices[:, :, 4:9] = quads[:, None, 8:13]
            batches.append(("text", vertices.reshape(-1, 9)))
        self.draw_calls = len(batches) + bool(backdrops and self._plain)
        self.vertices = sum(len(vertices) for _, vertices in batches)
        self._backdrops, self._plain, self._soft, self._texts = [], [], [], []
        if not batches:
            return
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA,
                          moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        if self.atlas is not None:
            self.atlas.use(location=0)
        for name, vertices in batches:
            layer = self._layers[name]
            if name == "plain" and backdrops:
                ctx.disable(moderngl.BLEND)
                layer.draw(vertices, self.width, self.height, count=6 * backdrops)
                ctx.enable(moderngl.BLEND)
                layer.draw_rest(6 * backdrops, len(vertices))
            else:
                ctx.enable(moderngl.BLEND)
                layer.draw(vertices, self.width, self.height)

    def gl_objects(self) -> tuple:
        """Every GL object the overlay holds (programs, buffers, vertex arrays)."""
        return tuple(thing for layer in self._layers.values()
                     for thing in (layer.program, layer.vbo, layer.vao))

    def release(self) -> None:
        self._backdrops, self._plain, self._soft, self._texts = [], [], [], []
        for layer in self._layers.values():
            layer.release()


def _segments(radius: float) -> int:
    """Slices of a circle: edges under a pixel from the true circle, 12 to 96."""
    return min(max(int(radius * 0.8), 12), 96)


@functools.cache
def _disc_template(count: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit disc's ``(6 count, 2)`` vertices and their edge values (0 at the centre, 1 at the
    rim): each slice a quad with two corners at the centre, so the soft edge's value runs
    from the centre to the rim."""
    angles = np.linspace(0.0, 2.0 * np.pi, count + 1)
    rim = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    centre = np.zeros((count, 2))
    corners = np.stack([centre, rim[:-1], rim[1:], centre], axis=1)[:, _CORNERS]
    edge = np.broadcast_to(np.array([0.0, 1.0, 1.0, 0.0])[_CORNERS], (count, 6))
    return (corners.reshape(-1, 2).astype(np.float32),
            np.ascontiguousarray(edge.reshape(-1)).astype(np.float32))

"""The 3D scene of a dancing screen: the character, the player's avatar, the sliding ghosts,
the flashes' rings, the stage and its soft shadows; on the calibration screen the silhouette to
match and the player's markers. It reads a :class:`~clonemotion.render.view.FrameView` and
draws into whatever framebuffer is bound; the :class:`~clonemotion.render.renderer.Renderer`
clears and composes it with the HUD.

Space and camera: display space (:mod:`clonemotion.render.view`: metres, Y up, floor Y = 0,
the character at the origin, screen right +X). The camera is fixed on the +Z side, a little
above the character's middle and looking slightly down, so the stage reads as a floor. It shows
at least :data:`HALF_HEIGHT_M` above and below the character's middle (the whole body, with room
for the HUD at the top and bottom) and at least :data:`HALF_WIDTH_M` to either side, so a ghost
entering :data:`~clonemotion.render.view.GHOST_FADE_IN_M` to the right is at the picture's
edge. Pixels (:func:`project`) have their origin top left, y down.

Figures are drawn as spheres (joints) and tapered cylinders (:data:`BONES`) from static
buffers: the figure's joints go to the shaders as a uniform array each draw, so a frame writes
no buffer but the flashes' one (grown only when a frame has more rings than it holds). The
buffers hold each sphere and cylinder as its own vertices rather than as GL instances: llvmpipe
runs its vertex pipeline once per instance, some 15 us each, which is most of a frame at 60
joints and bones a figure. Slot 22 of the joints array is the face (a visor on the front of
the head, so the picture shows whether the character faces the player), slot 23 the middle of
the head. Lighting is per vertex (one directional light, ambient, a rim), which keeps the
per-pixel work on a software rasteriser to one write; limbs' far sides are culled. Past that,
llvmpipe's cost is mostly per small triangle, so ghosts away from the character are drawn in
less detail and cast fewer shadow blobs; figures over the character (the arriving ghost, the
avatar) keep its detail, their shells a little wider so they stay outside its surface.

Order: the stage (one quad shaped per pixel, no depth: it is under everything), the opaque
character and markers, then blended with depth writes off: the shadows (soft discs on the
floor), the translucent figures farthest first (a figure's overlapping limbs blend over each
other, as glass would), then the flashes' rings on top of everything.
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np

from clonemotion.assets import assets_folder
from clonemotion.errors import DisplayError
from clonemotion.kinematics.game import GAME_JOINTS
from clonemotion.render.view import BONES, FLASH_S, CalibrationView, DanceView, FrameView

HALF_HEIGHT_M = 1.75  # shown above and below the character's middle, at least
HALF_WIDTH_M = 3.1  # shown either side of the character, at least
EYE_M = np.array([0.0, 2.3, 7.5])
TARGET_M = np.array([0.0, 0.88, 0.0])
NEAR_M, FAR_M = 0.5, 40.0
LIGHT = np.array([-0.45, 0.8, 0.55]) / np.linalg.norm([-0.45, 0.8, 0.55])

SLOTS = 24  # uniform joint slots: the 22 joints, the face, the middle of the head
FACE, HEAD_MIDDLE = 22, 23
_J = {name: index for index, name in enumerate(GAME_JOINTS)}

# Sphere radius at each joint (m); 0: not drawn. Bones taper between their ends' radii.
_JOINT_RADIUS_M = {
    "pelvis": 0.115, "spine": 0.0, "chest": 0.13, "neck": 0.05, "head": 0.06,
    "head_end": 0.07, "left_shoulder": 0.065, "left_elbow": 0.05, "left_hand": 0.045,
    "left_hand_end": 0.035, "left_hip": 0.085, "left_knee": 0.062, "left_foot": 0.052,
    "left_foot_end": 0.04,
}
_BONE_START_RADIUS_M = {"spine": 0.11}  # the trunk from the pelvis, whose own sphere is wider

SUIT = (0.20, 0.56, 0.78)
SLEEVE = (0.27, 0.68, 0.88)
TROUSERS = (0.17, 0.38, 0.64)
ACCENT = (0.98, 0.55, 0.38)
SKIN = (0.96, 0.78, 0.62)
VISOR = (0.08, 0.10, 0.18)

CHARACTER_TINT = (1.0, 1.0, 1.0, 1.0)
AVATAR_TINT = (0.35, 1.0, 0.62, 0.3)
GHOST_TINT = (0.62, 0.68, 0.9)
NEXT_GHOST_TINT = (1.0, 0.9, 0.35)
NEXT_GHOST_ALPHA = 0.75  # of the view's alpha: the character shows through the arriving ghost
SILHOUETTE_TINT = (0.55, 0.82, 1.0, 0.38)
MARKER_COLOUR = (0.35, 1.0, 0.55)
MARKER_RADIUS_M = 0.06
SHADOW_STRENGTH = 0.45

# Where the blob shadows fall from (midway between two joints) and their radius on the floor;
# a ghost casts only the first few (its pixels are most of a shadow's cost on llvmpipe).
SHADOW_POINTS = (("pelvis", "chest", 0.22), ("left_foot", "left_foot_end", 0.13),
                 ("right_foot", "right_foot_end", 0.13), ("left_knee", "left_knee", 0.1),
                 ("right_knee", "right_knee", 0.1), ("left_hand", "left_hand", 0.08),
                 ("right_hand", "right_hand", 0.08), ("head", "head_end", 0.12),
                 ("left_elbow", "left_elbow", 0.08), ("right_elbow", "right_elbow", 0.08))
GHOST_SHADOW_POINTS = 3
STAGE_RADII_M = (2.4, 1.1)  # an ellipse: wide enough for the ghosts' lane
# (its colours are in scene_floor.frag)


def _side(name: str) -> str:
    return name.replace("right_", "left_")


def _joint_radius(name: str) -> float:
    if name == "head":
        return 0.06
    return _JOINT_RADIUS_M[_side(name)]


def _joint_colour(name: str) -> tuple[float, float, float]:
    side = _side(name)
    if side in ("head", "head_end"):
        return SKIN
    if side in ("left_hand", "left_hand_end", "left_foot", "left_foot_end"):
        return ACCENT
    if side in ("left_elbow",):
        return SLEEVE
    if side in ("left_knee", "left_hip"):
        return TROUSERS
    return SUIT


def shader_folder() -> Path:
    """Where the GLSL files are: ``shaders`` of the game's assets (:mod:`clonemotion.assets`)."""
    folder = assets_folder() / "shaders"
    if not folder.is_dir():
        raise DisplayError(f"the shaders are missing: {folder} is not there; reinstall "
                           "CloneMotion or run it from its checkout")
    return folder


def load_program(ctx: moderngl.Context, vertex: str, fragment: str) -> moderngl.Program:
    """A program from two files of ``assets/shaders``; DisplayError naming the file that is
    missing or does not compile."""
    folder = shader_folder()
    sources = []
    for name in (vertex, fragment):
        path = folder / name
        try:
            sources.append(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise DisplayError(f"cannot read the shader {path}: {error.strerror}; reinstall "
                               "CloneMotion or restore the file from the checkout") from None
    try:
        return ctx.program(vertex_shader=sources[0], fragment_shader=sources[1])
    except moderngl.Error as error:
        raise DisplayError(f"the shaders {folder / vertex} and {fragment} do not compile on "
                           f"{ctx.info.get('GL_RENDERER', '?')}: {error}") from None


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def camera(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The fixed camera for a picture of ``width`` x ``height`` pixels: (view, projection),
    4x4 float64, acting on column vectors (``projection @ view @ [x, y, z, 1]``)."""
    aspect = width / max(height, 1)
    distance = float(np.linalg.norm(TARGET_M - EYE_M))
    half_height = max(HALF_HEIGHT_M, HALF_WIDTH_M / aspect)
    f = distance / half_height  # cot(fov / 2)
    projection = np.zeros((4, 4))
    projection[0, 0] = f / aspect
    projection[1, 1] = f
    projection[2, 2] = (FAR_M + NEAR_M) / (NEAR_M - FAR_M)
    projection[2, 3] = 2.0 * FAR_M * NEAR_M / (NEAR_M - FAR_M)
    projection[3, 2] = -1.0
    return _look_at(EYE_M.astype(np.float64), TARGET_M.astype(np.float64)), projection


def project(points_m: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel positions ``(N, 2)`` (top left origin, y down) of display-space points
    ``(N, 3)``."""
    view, projection = camera(width, height)
    points = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    clip = np.c_[points, np.ones(len(points))] @ (projection @ view).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.column_stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height])


def _matrix(matrix: np.ndarray) -> bytes:
    return np.ascontiguousarray(matrix.T, dtype=np.float32).tobytes()


def _sphere_mesh(segments: int = 8, rings: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A unit UV sphere: vertices ``(V, 3)`` (also the normals) and triangles, outward faces
    counter-clockwise."""
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    vertices = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1)
    grid = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b = grid[:-1, :-1], grid[:-1, 1:]
    c, d = grid[1:, :-1], grid[1:, 1:]
    # The pole rows' quads have a zero-area half: keep the other one there.
    top = np.stack([b, c, d], axis=-1)[0]
    middle = np.stack([a, c, b, b, c, d], axis=-1)[1:-1].reshape(-1, 3)
    bottom = np.stack([a, c, b], axis=-1)[-1]
    triangles = np.concatenate([top, middle, bottom])
    return vertices.reshape(-1, 3).astype(np.float32), triangles.astype(np.int32)


def _cylinder_mesh(sides: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A unit open cylinder as (cos, sin, t), t in {0, 1}: vertices and triangle indices."""
    angle = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.column_stack([np.cos(angle), np.sin(angle)])
    vertices = np.concatenate([np.c_[ring, np.zeros(sides)], np.c_[ring, np.ones(sides)]])
    k = np.arange(sides)
    n = (k + 1) % sides
    triangles = np.concatenate([np.stack([k, n, k + sides], 1),
                                np.stack([n, n + sides, k + sides], 1)])
    return vertices.astype(np.float32), triangles.astype(np.int32)


QUAD = (np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype=np.float32),
        np.array([[0, 1, 2], [2, 1, 3]], dtype=np.int32))


def _expand(name: str, mesh: tuple[np.ndarray, np.ndarray],
            rows: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """``mesh`` (vertices, triangles) repeated for each of ``rows`` (a structured array): the
    vertex count, vertices with the mesh's coordinates as field ``name`` followed by their
    row's fields, and the triangles' indices."""
    vertices, triangles = mesh
    fields = [(name, "f4", vertices.shape[1])] + [
        (field, rows.dtype.fields[field][0]) for field in rows.dtype.names]
    data = np.zeros((len(rows), len(vertices)), dtype=fields)
    data[name] = vertices[None]
    for field in rows.dtype.names:
        data[field] = rows[field][:, None] if rows[field].ndim == 1 else rows[field][:, None, :]
    indices = triangles[None] + (np.arange(len(rows)) * len(vertices))[:, None, None]
    return len(vertices), data.reshape(-1), indices.astype(np.int32).reshape(-1)


def _format(dtype: np.dtype) -> str:
    """The moderngl buffer format of a packed structured dtype of 4-byte fields."""
    parts = []
    for field in dtype.names:
        base, shape = dtype.fields[field][0].base, dtype.fields[field][0].shape
        parts.append(f"{int(np.prod(shape)) if shape else 1}{'i' if base.kind == 'i' else 'f'}")
    return " ".join(parts)


def figure_slots(joints_m: np.ndarray) -> np.ndarray:
    """The uniform slots of a figure ``(22, 3)``: its joints, its face and its head's middle.
    The face is in front of the head: across the shoulders and up, turned to the side the
    toes point to (that is a real direction, so a reflected figure faces the other way)."""
    joints = np.asarray(joints_m, dtype=np.float64)
    slots = np.zeros((SLOTS, 3), dtype=np.float32)
    slots[:len(joints)] = joints
    across = joints[_J["right_shoulder"]] - joints[_J["left_shoulder"]]
    forward = np.array([-across[2], 0.0, across[0]])  # up x across
    toes = (joints[_J["left_foot_end"]] - joints[_J["left_foot"]]
            + joints[_J["right_foot_end"]] - joints[_J["right_foot"]])
    if forward @ toes < 0.0:
        forward = -forward
    length = np.linalg.norm(forward)
    forward = forward / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
    middle = 0.5 * (joints[_J["head"]] + joints[_J["head_end"]])
    slots[HEAD_MIDDLE] = middle
    slots[FACE] = middle + forward * 0.055 + np.array([0.0, 0.01, 0.0])
    return slots


PROGRAMS = {"sphere": ("scene_sphere.vert", "scene_colour.frag"),
            "bone": ("scene_bone.vert", "scene_colour.frag"),
            "shadow": ("scene_shadow.vert", "scene_shadow.frag"),
            "flash": ("scene_flash.vert", "scene_flash.frag"),
            "stage": ("scene_floor.vert", "scene_floor.frag")}


def _load_programs(ctx: moderngl.Context) -> dict[str, moderngl.Program]:
    """Every program the scene uses; on an error the ones made are released."""
    programs: dict[str, moderngl.Program] = {}
    try:
        for name, (vertex, fragment) in PROGRAMS.items():
            programs[name] = load_program(ctx, vertex, fragment)
    except BaseException:
        for program in programs.values():
            program.release()
        raise
    return programs


class _Figures:
    """The programs and static instance data that draw any figure from its uniform slots."""

    def __init__(self, ctx: moderngl.Context, programs: dict[str, moderngl.Program]) -> None:
        self.ctx = ctx
        self.sphere, self.bone, self.shadow = (programs[name]
                                               for name in ("sphere", "bone", "shadow"))
        self.programs = (self.sphere, self.bone)
        joints, radii, colours = [], [], []
        for index, name in enumerate(GAME_JOINTS):
            if _joint_radius(name) > 0.0:
                joints.append(index)
                radii.append(_joint_radius(name))
                colours.append(_joint_colour(name))
        joints += [HEAD_MIDDLE, FACE]
        radii += [0.095, 0.05]
        colours += [SKIN, VISOR]
        joint_rows = np.zeros(len(joints), dtype=[("joint", "i4"), ("radius", "f4"),
                                                  ("colour", "f4", 3)])
        joint_rows["joint"], joint_rows["radius"], joint_rows["colour"] = joints, radii, colours
        marker_rows = np.zeros(5, dtype=joint_rows.dtype)
        marker_rows["joint"] = np.arange(5)
        marker_rows["radius"] = MARKER_RADIUS_M
        marker_rows["colour"] = MARKER_COLOUR

        bone_rows = np.zeros(len(BONES), dtype=[("joints", "i4", 2), ("radii", "f4", 2),
                                                ("colour", "f4", 3)])
        for row, (child, parent) in zip(bone_rows, BONES):
            name = GAME_JOINTS[child]
            start = _BONE_START_RADIUS_M.get(GAME_JOINTS[parent],
                                             _joint_radius(GAME_JOINTS[parent]))
            row["joints"] = (parent, child)
            row["radii"] = (min(start, 0.12), _joint_radius(name))
            row["colour"] = _joint_colour(name)

        shadow_rows = np.zeros(len(SHADOW_POINTS), dtype=[("joints", "i4", 2), ("size", "f4")])
        shadow_rows["joints"] = [(_J[a], _J[b]) for a, b, _ in SHADOW_POINTS]
        shadow_rows["size"] = [size for _, _, size in SHADOW_POINTS]

        self.buffers: list[moderngl.Buffer] = []
        self.spheres = self._mesh(self.sphere, "position", _sphere_mesh(), joint_rows)
        self.markers = self._mesh(self.sphere, "position", _sphere_mesh(), marker_rows)
        self.sphere_indices = 3 * len(_sphere_mesh()[1])
        self.bones = self._mesh(self.bone, "position", _cylinder_mesh(), bone_rows)
        # Ghosts away from the character in less detail (half the triangles; llvmpipe's cost
        # is mostly per triangle at these sizes), without the small end spheres the bones
        # reach anyway. Figures over the character keep its detail, so their shells, a little
        # wider, stay outside its surface everywhere.
        coarse = joint_rows[joint_rows["radius"] >= 0.045]
        self.coarse_spheres = self._mesh(self.sphere, "position", _sphere_mesh(6, 4), coarse)
        self.coarse_bones = self._mesh(self.bone, "position", _cylinder_mesh(6), bone_rows)
        self.shadows = self._mesh(self.shadow, "corner", QUAD, shadow_rows)
        self.vertex_arrays = (self.spheres, self.markers, self.bones, self.coarse_spheres,
                              self.coarse_bones, self.shadows)
        self._alpha = np.ones(SLOTS, dtype=np.float32)
        self._style: tuple | None = None

    def _mesh(self, program: moderngl.Program, name: str,
              mesh: tuple[np.ndarray, np.ndarray], rows: np.ndarray) -> moderngl.VertexArray:
        """One static draw of ``mesh`` once per row, the row's fields repeated in each of its
        vertices (llvmpipe runs its vertex pipeline once per instance, so real instancing
        costs about 15 us an instance there; this costs one draw)."""
        vertices, vertex_data, indices = _expand(name, mesh, rows)
        vbo, ibo = self.ctx.buffer(vertex_data.tobytes()), self.ctx.buffer(indices.tobytes())
        self.buffers += [vbo, ibo]
        return self.ctx.vertex_array(program, [(vbo, _format(vertex_data.dtype),
                                                *(f"in_{f}" for f in vertex_data.dtype.names))],
                                     index_buffer=ibo)

    def frame(self, view_projection: bytes, eye: np.ndarray) -> None:
        """The camera (set when the picture's size changes: the programs keep it)."""
        for program in (*self.programs, self.shadow):
            program["u_view_projection"].write(view_projection)
        for program in self.programs:
            program["u_eye"].value = tuple(float(v) for v in eye)
            program["u_light"].value = tuple(float(v) for v in LIGHT)

    def load(self, slots: np.ndarray, alpha: np.ndarray | None,
             programs: tuple[moderngl.Program, ...]) -> None:
        """Put a figure's slots and per-joint alphas (None: all 1) into the programs."""
        self._alpha[:] = 1.0
        if alpha is not None:
            self._alpha[:len(alpha)] = np.clip(alpha, 0.0, 1.0)
            self._alpha[FACE] = self._alpha[HEAD_MIDDLE] = self._alpha[_J["head"]]
        joints = np.ascontiguousarray(slots, dtype=np.float32).tobytes()
        alphas = self._alpha.tobytes()
        for program in programs:
            program["u_joints"].write(joints)
            program["u_alpha"].write(alphas)

    def style(self, tint: tuple[float, float, float, float], tint_mix: float,
              radius_scale: float = 1.0, emissive: float = 0.0) -> None:
        style = (tuple(tint), tint_mix, radius_scale, emissive)
        if style == self._style:
            return
        self._style = style
        for program in self.programs:
            program["u_tint"].value = tint
            program["u_tint_mix"].value = tint_mix
            program["u_radius_scale"].value = radius_scale
            program["u_emissive"].value = emissive

    def draw(self, coarse: bool = False) -> None:
        self.ctx.enable(moderngl.CULL_FACE)  # the far sides are never seen
        (self.coarse_spheres if coarse else self.spheres).render(moderngl.TRIANGLES)
        (self.coarse_bones if coarse else self.bones).render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.CULL_FACE)

    def draw_shadow(self, strength: float, points: int = len(SHADOW_POINTS)) -> None:
        """The first ``points`` of :data:`SHADOW_POINTS`' blobs."""
        self.shadow["u_strength"].value = strength
        self.shadows.render(moderngl.TRIANGLES, vertices=6 * points)

    def release(self) -> None:
        for thing in (*self.vertex_arrays, *self.buffers, *self.programs, self.shadow):
            thing.release()


class _Flashes:
    """The flashes' rings: one vertex buffer (each ring's data in its quad's four vertices),
    written each frame, grown when a frame has more rings than it holds."""

    ROW = np.dtype([("centre", "f4", 3), ("colour", "f4", 3), ("life", "f4")])

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program) -> None:
        self.ctx = ctx
        self.program = program
        self.capacity = 0
        self.buffer: moderngl.Buffer | None = None
        self.indices: moderngl.Buffer | None = None
        self.vertex_array: moderngl.VertexArray | None = None
        self._grow(16)

    def _grow(self, capacity: int) -> None:
        self._release_buffers()
        self.capacity = capacity
        _, vertices, indices = _expand("corner", QUAD, np.zeros(capacity, self.ROW))
        self.buffer = self.ctx.buffer(vertices.tobytes(), dynamic=True)
        self.indices = self.ctx.buffer(indices.tobytes())
        self.vertex_array = self.ctx.vertex_array(
            self.program, [(self.buffer, _format(vertices.dtype),
                            *(f"in_{f}" for f in vertices.dtype.names))],
            index_buffer=self.indices)

    def camera(self, view_projection: bytes, view: np.ndarray) -> None:
        self.program["u_view_projection"].write(view_projection)
        self.program["u_camera_right"].value = tuple(float(v) for v in view[0, :3])
        self.program["u_camera_up"].value = tuple(float(v) for v in view[1, :3])

    def draw(self, flashes) -> None:
        if not flashes:
            return
        rows = np.zeros(len(flashes), dtype=self.ROW)
        for row, flash in zip(rows, flashes):
            row["centre"] = flash.position_m
            row["colour"] = flash.colour
            row["life"] = np.clip(flash.age_s / FLASH_S, 0.0, 1.0)
        # back to front: the farthest from the camera first
        rows = rows[np.argsort(-np.linalg.norm(rows["centre"] - EYE_M, axis=1), kind="stable")]
        if len(rows) > self.capacity:
            self._grow(max(len(rows), 2 * self.capacity))
        _, vertices, _ = _expand("corner", QUAD, rows)
        self.buffer.write(vertices.tobytes())
        self.vertex_array.render(moderngl.TRIANGLES, vertices=6 * len(rows))

    def _release_buffers(self) -> None:
        for thing in (self.vertex_array, self.buffer, self.indices):
            if thing is not None:
                thing.release()

    def release(self) -> None:
        self._release_buffers()
        self.program.release()


class Scene:
    """Draws a view's 3D part into the bound framebuffer (see the module docstring)."""

    camera = staticmethod(camera)
    project = staticmethod(project)

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        programs = _load_programs(ctx)  # first: a missing shader leaves nothing behind
        self.figures = _Figures(ctx, programs)
        self.flashes = _Flashes(ctx, programs["flash"])
        self.stage_program = programs["stage"]
        self.stage_program["u_radii"].value = STAGE_RADII_M
        self.stage_buffer = ctx.buffer(QUAD[0].tobytes())
        self.stage = ctx.vertex_array(self.stage_program, [(self.stage_buffer, "2f",
                                                            "in_corner")])
        self._camera: tuple[int, int] | None = None

    def _use_camera(self, width: int, height: int) -> None:
        """Give the programs the camera for this picture size, when it changed."""
        if self._camera == (width, height):
            return
        view, projection = camera(width, height)
        view_projection = _matrix(projection @ view)
        self.figures.frame(view_projection, EYE_M)
        self.flashes.camera(view_projection, view)
        self.stage_program["u_view_projection"].write(view_projection)
        self._camera = (width, height)

    def draw(self, view: FrameView, width: int, height: int) -> None:
        """Draw the view's figures (nothing on a screen that neither dances nor
        calibrates); the caller has bound the framebuffer and set the viewport."""
        if view.dance is None and view.calibration is None:
            return
        ctx, figures = self.ctx, self.figures
        target = ctx.fbo
        self._use_camera(width, height)
        # The stage first, below everything: no depth needed (llvmpipe's cheapest pixels).
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE | moderngl.DEPTH_TEST)
        self.stage.render(moderngl.TRIANGLE_STRIP)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<="
        target.depth_mask = True

        # (slots, per-joint alpha, tint rgba, tint mix, radius scale, emissive, coarse)
        translucent = []
        shadows = []
        if view.dance is not None:
            dance: DanceView = view.dance
            character = figure_slots(dance.character_m)
            figures.load(character, None, figures.programs)
            figures.style(CHARACTER_TINT, 0.0)
            figures.draw()
            shadows.append((character, None, SHADOW_STRENGTH, len(SHADOW_POINTS)))
            for ghost in dance.ghosts:
                slots = figure_slots(ghost.joints_m)
                tint = NEXT_GHOST_TINT if ghost.is_next else GHOST_TINT
                alpha = (NEXT_GHOST_ALPHA if ghost.is_next else 1.0) * ghost.alpha
                # over the character: a shell around it; away from it: its own size, coarse
                apart = ghost.offset_m > 0.3
                translucent.append((slots, None, (*tint, alpha), 0.85, 1.0 if apart else 1.1,
                                    0.9 if ghost.is_next else 0.3, apart))
                shadows.append((slots, None, SHADOW_STRENGTH * ghost.alpha, GHOST_SHADOW_POINTS))
            if dance.avatar_m is not None:
                translucent.append((figure_slots(dance.avatar_m), dance.avatar_confidence,
                                    AVATAR_TINT, 0.9, 1.2, 0.15, False))
        if view.calibration is not None:
            calibration: CalibrationView = view.calibration
            silhouette = figure_slots(calibration.silhouette_m)
            translucent.append((silhouette, None, SILHOUETTE_TINT, 1.0, 1.0, 0.1, False))
            shadows.append((silhouette, None, SHADOW_STRENGTH * 0.6, len(SHADOW_POINTS)))
            if calibration.markers_m is not None:
                self._draw_markers(np.asarray(calibration.markers_m))

        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        target.depth_mask = False
        for slots, alpha, strength, points in shadows:
            figures.load(slots, alpha, (figures.shadow,))
            figures.draw_shadow(strength, points)

        # Translucent figures, farthest first, each limb's near side only (back faces culled);
        # overlapping limbs of one figure blend over each other, as glass would.
        translucent.sort(key=lambda item: -float(np.linalg.norm(item[0][_J["pelvis"]] - EYE_M)))
        for slots, alpha, tint, tint_mix, scale, emissive, coarse in translucent:
            figures.load(slots, alpha, figures.programs)
            figures.style(tint, tint_mix, scale, emissive)
            figures.draw(coarse)

        if view.dance is not None and view.dance.flashes:
            ctx.disable(moderngl.DEPTH_TEST)
            self.flashes.draw(view.dance.flashes)
        target.depth_mask = True
        ctx.disable(moderngl.DEPTH_TEST)

    def _draw_markers(self, markers_m: np.ndarray) -> None:
        """The seen markers as bright spheres (NaN rows are unseen and skipped)."""
        seen = markers_m[np.isfinite(markers_m).all(axis=1)]
        if not len(seen):
            return
        slots = np.zeros((SLOTS, 3), dtype=np.float32)
        slots[:len(seen)] = seen
        figures = self.figures
        figures.load(slots, None, (figures.sphere,))
        figures.style((*MARKER_COLOUR, 1.0), 0.0, 1.0, 0.75)
        figures.markers.render(moderngl.TRIANGLES, vertices=figures.sphere_indices * len(seen))

    def release(self) -> None:
        """Free every GL object the scene made."""
        self.figures.release()
        self.flashes.release()
        self.stage.release()
        self.stage_buffer.release()
        self.stage_program.release()

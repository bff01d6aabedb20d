"""The one renderer, for windows and headless frames: instanced meshes, a ground, MSAA, sRGB.

It draws a ``Stage``'s batches into its own multisampled framebuffer, resolves it, and either
reads the pixels back (headless) or copies them to a window. GL objects are created once (a
mesh program variant for emissive textures when a mesh first needs it: ``program_for``); each
frame writes only the instance buffers and a few uniforms.
"""

from __future__ import annotations

import ctypes
import functools
from typing import TYPE_CHECKING

import numpy as np

from player.errors import InvalidArgumentError
from player.maths.colour import srgb_to_linear
from player.maths.transforms import to_gl, unit_vector
from player.rendering.blending import back_to_front
from player.rendering.camera import Camera
from player.rendering.context import built, check_gl, shader
from player.rendering.gpu_mesh import (
    EMISSION_DEFINES,
    EMISSION_FACTOR,
    GpuMesh,
    PreparedBatch,
    emission,
    skinned,
)
from player.rendering.stage import Environment, MeshBatch, Stage
from player.rendering.winding import FRONT, VARIES

if TYPE_CHECKING:
    import moderngl

MAX_SIZE = 8192

#: Kinds of GL object ``gl_object_counts`` counts: (glIs*, glGen*) by kind; programs and shaders
#: share one namespace, whose next name glCreateProgram gives.
GL_OBJECT_KINDS = {
    "buffers": ("glIsBuffer", "glGenBuffers"),
    "textures": ("glIsTexture", "glGenTextures"),
    "renderbuffers": ("glIsRenderbuffer", "glGenRenderbuffers"),
    "framebuffers": ("glIsFramebuffer", "glGenFramebuffers"),
    "vertex_arrays": ("glIsVertexArray", "glGenVertexArrays"),
    "samplers": ("glIsSampler", "glGenSamplers"),
    "queries": ("glIsQuery", "glGenQueries"),
    "programs": ("glIsProgram", None),
    "shaders": ("glIsShader", None),
}
GL_DELETE_STATUS = 0x8B80


@functools.cache
def _gl(name: str) -> ctypes._CFuncPtr:
    """A GL entry point of libglvnd's dispatch library (else Mesa's libGL); it calls the current context."""
    for library in ("libOpenGL.so.0", "libGL.so.1"):
        try:
            function = getattr(ctypes.CDLL(library), name)
            break
        except (OSError, AttributeError):
            continue
    else:
        raise OSError(f"no OpenGL library (libOpenGL.so.0 or libGL.so.1) with {name}")
    uint = ctypes.c_uint
    if name.startswith("glIs"):
        function.restype, function.argtypes = ctypes.c_ubyte, [uint]
    elif name in ("glGetProgramiv", "glGetShaderiv"):
        function.restype, function.argtypes = None, [uint, uint, ctypes.POINTER(ctypes.c_int)]
    elif name == "glCreateProgram":
        function.restype, function.argtypes = uint, []
    elif name == "glDeleteProgram":
        function.restype, function.argtypes = None, [uint]
    else:  # glGen* and glDelete*: a count and an array of names
        function.restype, function.argtypes = None, [ctypes.c_int, ctypes.POINTER(uint)]
    return function


def _alive(kind: str, name: int) -> bool:
    """Whether GL object ``name`` of ``kind`` exists and the program has not deleted it.

    A deleted program (and its shaders) may live on while the driver still uses it; it is
    flagged (GL_DELETE_STATUS) and freed later by GL, so it is not counted.
    """
    if not _gl(GL_OBJECT_KINDS[kind][0])(name):
        return False
    if kind not in ("programs", "shaders"):
        return True
    status = ctypes.c_int(0)
    query = _gl("glGetProgramiv" if kind == "programs" else "glGetShaderiv")
    query(name, GL_DELETE_STATUS, ctypes.byref(status))
    return not status.value


def gl_object_counts(ctx: moderngl.Context) -> dict[str, int]:
    """How many GL objects of each kind (``GL_OBJECT_KINDS``) the program holds in ``ctx`` now.

    A leak check that sees every object, whoever made it and whether or not a Python object
    still refers to it: each kind's names from 1 up to the next unused one are probed with
    ``glIs*`` (drivers need not reuse freed names, so a gap in the names does not end the
    scan). Needs libglvnd or Mesa's libGL. ``ctx`` is made current and left current (leaving
    a ``with ctx`` block would leave no context current).
    """
    ctx.__enter__()
    next_shader = _gl("glCreateProgram")()  # programs and shaders share one namespace
    _gl("glDeleteProgram")(next_shader)
    counts = {}
    for kind, (_, generate) in GL_OBJECT_KINDS.items():
        upper = next_shader
        if generate is not None:
            name = ctypes.c_uint(0)
            _gl(generate)(1, ctypes.byref(name))
            _gl("glDelete" + generate.removeprefix("glGen"))(1, ctypes.byref(name))
            upper = name.value
        counts[kind] = sum(1 for index in range(1, upper) if _alive(kind, index))
    return counts


#: Directional lights the shaders add up (``MAX_LIGHTS`` in shaders/lighting.glsl).
MAX_DIRECTIONAL_LIGHTS = 4


def ground_cell(extent: float) -> float:
    """A round checker size (1, 2 or 5 times a power of ten) giving about ten squares across."""
    raw = max(extent, 1e-6) / 10.0
    power = 10.0 ** np.floor(np.log10(raw))
    return float(min((f * power for f in (1.0, 2.0, 5.0, 10.0)), key=lambda c: abs(np.log(c / raw))))


#: MSAA sample counts a framebuffer takes (0: off).
SAMPLE_COUNTS = (0, 1, 2, 4, 8, 16)


def checked_target(size: object, samples: object) -> tuple[tuple[int, int], int]:
    """``size`` (width, height) as two whole numbers and ``samples`` one of ``SAMPLE_COUNTS``,
    else ``InvalidArgumentError`` (the size's range is checked with the framebuffers)."""
    whole = (int, np.integer)
    if (
        not isinstance(size, tuple | list)
        or len(size) != 2
        or any(isinstance(v, bool) or not isinstance(v, whole) for v in size)
    ):
        raise InvalidArgumentError(
            f"size must be (width, height), two whole numbers, got {size!r}", field="size"
        )
    if isinstance(samples, bool) or not isinstance(samples, whole) or samples not in SAMPLE_COUNTS:
        raise InvalidArgumentError(
            f"samples must be one of {', '.join(map(str, SAMPLE_COUNTS))}, got {samples!r}", field="samples"
        )
    return (int(size[0]), int(size[1])), int(samples)


class Renderer:
    """Draws stages at ``size`` (width, height) with ``samples`` MSAA samples (0 = off)."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], samples: int = 4) -> None:
        size, samples = checked_target(size, samples)
        self.ctx = ctx
        self.samples = min(int(samples), ctx.max_samples) if samples else 0
        self.meshes: dict[int, GpuMesh] = {}
        self._stage_meshes: list = []
        self.framebuffers: list = []
        self.size = (0, 0)
        self.mesh_program = self.skinned_program = self.ground_program = None
        #: The mesh programs made so far, by (skinned, ``gpu_mesh.EMISSION_*``): the two without
        #: an emissive texture at once, the others when a mesh first needs them (``program_for``).
        self.programs: dict[tuple[bool, int], moderngl.Program] = {}
        self.ground_vertices = self.ground_vao = None
        try:  # a failure part way (a bad size, a shader the driver refuses) frees what was made
            self.mesh_program = self.program_for(False)
            self.skinned_program = self.program_for(True)
            self.ground_program = built(
                ctx.program, vertex_shader=shader("ground.vert"), fragment_shader=shader("ground.frag")
            )
            square = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float32)
            self.ground_vertices = ctx.buffer(square.tobytes())
            self.ground_vao = ctx.vertex_array(
                self.ground_program, [(self.ground_vertices, "2f", "in_position")]
            )
            self.resize(size)
        except BaseException:
            self.release()
            raise

    # -- framebuffers ---------------------------------------------------------------------
    def resize(self, size: tuple[int, int]) -> None:
        """(Re)create the framebuffers for a new size (only when it changes)."""
        width, height = (int(v) for v in size)
        if not (0 < width <= MAX_SIZE and 0 < height <= MAX_SIZE):
            raise InvalidArgumentError(
                f"image size must be 1..{MAX_SIZE} pixels a side, got {width}x{height}", field="size"
            )
        if (width, height) == self.size:
            return
        self._release_framebuffers()
        self.size = (0, 0)
        ctx = self.ctx
        made = self.framebuffers  # listed as soon as each exists: a failure part way frees them

        def listed(obj):
            made.append(obj)
            return obj

        self.resolved_color = listed(ctx.renderbuffer((width, height), 4))
        self.resolved_depth = listed(ctx.depth_renderbuffer((width, height)))
        self.resolved = listed(ctx.framebuffer([self.resolved_color], self.resolved_depth))
        self.target = self.resolved
        if self.samples:
            color = listed(ctx.renderbuffer((width, height), 4, samples=self.samples))
            depth = listed(ctx.depth_renderbuffer((width, height), samples=self.samples))
            self.target = listed(ctx.framebuffer([color], depth))
        self.size = (width, height)

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.size[0] / self.size[1]

    # -- meshes ---------------------------------------------------------------------------
    def program_for(self, skinned: bool, emission: int = EMISSION_FACTOR) -> moderngl.Program:
        """The mesh program for skinned (``skinned.vert``) or rigid (``mesh.vert``) meshes whose
        light ``emission`` is drawn as ``gpu_mesh.EMISSION_*`` says (a factor alone, or an
        emissive texture at the base colour UVs or at its own: ``EMISSION_DEFINES``); made
        once, on first use, so meshes without an emissive texture pay nothing for one."""
        key = (bool(skinned), int(emission))
        if key not in self.programs:
            defines = EMISSION_DEFINES[key[1]]
            self.programs[key] = built(
                self.ctx.program,
                vertex_shader=shader("skinned.vert" if skinned else "mesh.vert", defines),
                fragment_shader=shader("mesh.frag", defines),
            )
        return self.programs[key]

    def gpu_mesh(self, stage: Stage, index: int) -> GpuMesh:
        """The GPU copy of ``stage.meshes[index]``, uploaded on first use (GPU animation writes it)."""
        return self._gpu_mesh(stage, index)

    def _gpu_mesh(self, stage: Stage, index: int) -> GpuMesh:
        """The GPU copy of ``stage.meshes[index]``, uploaded on first use."""
        if self._stage_meshes is not stage.meshes:
            self.release_meshes()
            self._stage_meshes = stage.meshes
        if index not in self.meshes:
            mesh = stage.meshes[index]
            program = self.program_for(skinned(mesh), emission(mesh))
            self.meshes[index] = GpuMesh(self.ctx, program, mesh)
        return self.meshes[index]

    def release_meshes(self) -> None:
        """Free the GPU copies of the current stage's meshes (a stage drawn later uploads its own)."""
        for mesh in self.meshes.values():
            mesh.release()
        self.meshes.clear()
        self._stage_meshes = []

    # -- drawing --------------------------------------------------------------------------
    def _lighting(self, program: moderngl.Program, environment: Environment, camera: Camera) -> None:
        """Light uniforms: every directional light (at most ``MAX_DIRECTIONAL_LIGHTS``) and the
        sum of the ambient ones."""
        directional = [light for light in environment.lights if light.kind == "directional"]
        if len(directional) > MAX_DIRECTIONAL_LIGHTS:
            raise InvalidArgumentError(
                f"at most {MAX_DIRECTIONAL_LIGHTS} directional lights are drawn, got {len(directional)}",
                field="lights",
            )
        ambient = sum((light.color for light in environment.lights if light.kind == "ambient"), np.zeros(3))
        directions = np.tile([0.0, -1.0, 0.0], (MAX_DIRECTIONAL_LIGHTS, 1))
        colors = np.zeros((MAX_DIRECTIONAL_LIGHTS, 3))
        for slot, light in enumerate(directional):
            directions[slot] = unit_vector(light.direction)
            colors[slot] = light.color
        # As many as the compiled shader kept (a driver may drop array entries it proves unused).
        kept = program["u_light_directions"].array_length
        program["u_light_directions"].value = [tuple(d) for d in directions[:kept]]
        program["u_light_colors"].value = [tuple(c) for c in colors[: program["u_light_colors"].array_length]]
        program["u_light_count"].value = len(directional)
        program["u_ambient"].value = tuple(ambient)
        program["u_eye"].value = tuple(camera.position)

    def render(
        self,
        stage: Stage,
        batches: list[MeshBatch | PreparedBatch],
        camera: Camera,
        ground: tuple[np.ndarray, float, float] | None,
    ) -> None:
        """Draw ``batches`` (and the ground: centre (x, z), half size and height) into the framebuffer.

        ``PreparedBatch`` entries are drawn from rows the GPU already wrote (gpu_animation).
        """
        ctx = self.ctx
        environment = stage.environment
        self.target.use()
        ctx.viewport = (0, 0, *self.size)
        ctx.clear(*environment.background, 1.0, depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE)
        view_projection = tuple(to_gl(camera.view_projection(self.aspect)).ravel())
        if environment.ground_pattern is not None and ground is not None:
            center, half, height = ground
            program = self.ground_program
            self._lighting(program, environment, camera)
            program["u_view_projection"].value = view_projection
            program["u_half_size"].value = float(half)
            program["u_center"].value = (float(center[0]), float(center[1]))
            program["u_height"].value = float(height)
            program["u_cell"].value = ground_cell(half)
            program["u_pattern"].value = 0 if environment.ground_pattern == "checker" else 1
            a, b = (tuple(srgb_to_linear(c[:3])) for c in environment.ground_colors)
            program["u_color_a"].value, program["u_color_b"].value = a, b
            program["u_background"].value = tuple(srgb_to_linear(environment.background))
            self.ground_vao.render()
        meshes = [(self._gpu_mesh(stage, batch.mesh), batch) for batch in batches]  # (programs first)
        for program in self.programs.values():
            self._lighting(program, environment, camera)
            program["u_view_projection"].value = view_projection
        blended = [pair for pair in meshes if getattr(pair[0].mesh, "alpha_mode", "OPAQUE") == "BLEND"]
        opaque = [pair for pair in meshes if pair not in blended]
        for mesh, batch in opaque:  # opaque and masked first, then blended ones over them
            self._cull(mesh, batch.winding)
            self._draw(mesh, batch)
        if blended:
            ctx.enable(ctx.BLEND)
            ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
            self.target.depth_mask = False  # moderngl keeps the depth mask on the framebuffer
            try:
                for mesh, batch in back_to_front(blended, camera.position, camera.target):
                    if getattr(mesh.mesh, "double_sided", True):
                        # Back faces first: on a closed surface they lie behind the front faces,
                        # which then blend over them (in index order the far side could cover
                        # the near one); the second pass draws the rows the first one wrote.
                        self._cull(mesh, batch.winding, "back")
                        self._draw(mesh, batch)
                        self._cull(mesh, batch.winding, "front")
                        self._draw(mesh, batch, again=True)
                    else:
                        self._cull(mesh, batch.winding)
                        self._draw(mesh, batch)
            finally:  # a failing draw must not leave later frames' clears without depth
                self.target.depth_mask = True
                ctx.disable(ctx.BLEND)
        ctx.disable(ctx.CULL_FACE)
        if self.target is not self.resolved:
            ctx.copy_framebuffer(self.resolved, self.target)
        check_gl(ctx, "drawing the frame")  # never a silently wrong frame

    @staticmethod
    def _draw(mesh: GpuMesh, batch: MeshBatch | PreparedBatch, again: bool = False) -> None:
        """One instanced draw: prepared rows as they are, CPU batches uploaded first (``again``:
        drawn a second time from the rows and palettes their first draw uploaded)."""
        if isinstance(batch, PreparedBatch):
            mesh.draw_prepared(batch.count, batch.joint_count, batch.morph_weights)
        elif again:
            joints = 0 if batch.palette is None else batch.palette.shape[1]
            mesh.draw_prepared(len(batch.matrices), joints, batch.morph_weights)
        else:
            mesh.draw(batch.matrices, batch.tints, batch.palette, batch.morph_weights)

    def _cull(self, mesh: GpuMesh, winding: int = FRONT, shown: str | None = None) -> None:
        """Show the faces ``shown``: ``front`` or ``back`` faces only, else the material's own
        (single-sided materials cull back faces; double-sided ones show both sides).

        Mirrored draws (``winding``) show their front faces clockwise, so GL culls the other
        winding; where instances differ, the fragment shader culls (``u_cull``).
        """
        if shown is None:
            shown = "both" if getattr(mesh.mesh, "double_sided", True) else "front"
        culled = {"both": 0, "front": 1, "back": 2}[shown]  # the shader's: none, back, front faces
        for program in self.programs.values():  # the programs meshes draw with
            if "u_cull" in program:
                program["u_cull"].value = culled if winding == VARIES else 0
        if shown != "both" and winding != VARIES:
            self.ctx.front_face = "ccw"
            self.ctx.cull_face = "back" if (shown == "front") == (winding == FRONT) else "front"
            self.ctx.enable(self.ctx.CULL_FACE)
        else:
            self.ctx.disable(self.ctx.CULL_FACE)

    def read(self) -> np.ndarray:
        """The resolved image as (H, W, 3) uint8, top row first."""
        width, height = self.size
        data = self.resolved.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)[::-1].copy()

    def present(self, screen: moderngl.Framebuffer, size: tuple[int, int]) -> None:
        """Copy the resolved image to a window's framebuffer of ``size``."""
        if size == self.size:
            self.ctx.copy_framebuffer(screen, self.resolved)

    def _release_framebuffers(self) -> None:
        """Free the framebuffers, binding the default one first: moderngl restores the last
        bound framebuffer when it makes a new one, and a freed one would be a GL error."""
        if self.framebuffers:
            self.ctx.detect_framebuffer(0).use()
        for obj in reversed(self.framebuffers):  # framebuffers before their attachments
            obj.release()
        self.framebuffers = []

    def release(self) -> None:
        """Free every GL object this renderer made (calling it again does nothing)."""
        self.release_meshes()
        self._release_framebuffers()
        for obj in (self.ground_vao, self.ground_vertices, *self.programs.values(), self.ground_program):
            if obj is not None:
                obj.release()
        self.programs = {}

"""Running ``shaders/animate.comp``: the OpenGL 4.3 check, compiling a pass, uniforms, dispatch, barriers.

Every GPU animation pass is one compute program over a flat range of invocations, with its
inputs and outputs in storage buffers at fixed bindings. This module holds that contract with
the shader (binding slots, work-group size) and the few calls that run a pass, so the clip and
crowd modules only say which buffers go where and how many invocations they need.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from player.rendering.context import GraphicsUnavailableError, built, shader

if TYPE_CHECKING:
    import moderngl

#: OpenGL version with compute shaders and storage buffers.
COMPUTE_GL_VERSION = 430
#: Invocations per work group (llvmpipe runs them as SIMD lanes).
LOCAL_SIZE = 64
#: Largest work-group count along one axis that GL 4.3 guarantees.
MAX_GROUPS = 65535

# Storage buffer bindings (animate.comp).
TIMES, CHANNELS, KEY_TIMES, KEY_DATA, NODES, POSE, WORLD = range(7)
PLACEMENT, TINTS, SLOTS, MESH_NODES, ROWS, JOINTS, BUCKETS = range(7, 14)


def require_compute(ctx: moderngl.Context) -> None:
    """Raise ``GraphicsUnavailableError`` unless ``ctx`` has compute shaders (OpenGL 4.3+)."""
    version = int(getattr(ctx, "version_code", 0) or 0)
    if version < COMPUTE_GL_VERSION:
        raise GraphicsUnavailableError(
            f"GPU animation needs OpenGL {COMPUTE_GL_VERSION // 100}.{COMPUTE_GL_VERSION % 100 // 10} "
            f"compute shaders; this context has OpenGL {version // 100}.{version % 100 // 10}"
        )


#: Code paths of the ANIMATE pass a clip may leave out (``compute_program(features=...)``); KEY_FIX:
#: vector lanes whose spans do not start at their keys (step_next), fixed up on keys.
FEATURES = ("VECTOR", "STEP", "SLERP", "SQUAD", "CUBIC", "CYCLE_OFFSET", "LINEAR", "KEY_FIX")


def compute_program(
    ctx: moderngl.Context,
    stage: str,
    node_count: int = 1,
    features: frozenset[str] = frozenset(FEATURES),
    main: str = "",
    uniform_keys: int = 0,
) -> moderngl.ComputeShader:
    """``animate.comp`` compiled for one pass (``ANIMATE``, ``ROWS``, ``TINTS``, ``PALETTE``).

    ``features`` names the lane kinds and extrapolation modes the clip uses; the others'
    code is left out (``HAS_<feature>`` 0). llvmpipe runs the code of every branch under masks,
    so code a clip never takes still costs there. ``main``, if given, replaces the ANIMATE
    pass's loop ``main`` (``animate_source.animate_main``). ``uniform_keys``, if not 0, reads
    the key data from a uniform block of that many vec4s (bound at ``KEY_DATA``) instead of
    a storage buffer.
    """
    version, _, body = shader("animate.comp").partition("\n")
    values = {"PASS_" + stage: 1, "LOCAL_SIZE": LOCAL_SIZE, "NODE_COUNT": max(node_count, 1)}
    values.update({f"HAS_{name}": int(name in features) for name in FEATURES})
    if main:
        values["GENERATED_MAIN"] = 1
    if uniform_keys:
        values["KEYS_UNIFORM"] = int(uniform_keys)
    defines = "".join(f"#define {name} {value}\n" for name, value in values.items())
    return built(ctx.compute_shader, f"{version}\n{defines}{body}{main}")


def uniform_block_bytes(ctx: moderngl.Context) -> int:
    """The largest uniform block a shader may declare here (GL guarantees 16 KiB)."""
    return int(ctx.info.get("GL_MAX_UNIFORM_BLOCK_SIZE", 16384))


def software_renderer(ctx: moderngl.Context) -> bool:
    """True when the GL runs on the CPU (Mesa's llvmpipe, softpipe or swrast)."""
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(name in renderer for name in ("llvmpipe", "softpipe", "swrast"))


def storage_limits(ctx: moderngl.Context) -> tuple[int, int]:
    """Storage blocks one compute program may use, and storage-buffer binding points, here."""
    blocks = ctx.info.get("GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS", 8)
    bindings = ctx.info.get("GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS", 8)
    return int(blocks), int(bindings)


def set_uniforms(program: moderngl.ComputeShader, **values: int) -> None:
    """Set integer uniforms the program uses (the compiler may drop unused ones)."""
    for name, value in values.items():
        if name in program:
            program[name].value = int(value)


def dispatch(program: moderngl.ComputeShader, invocations: int) -> None:
    """Run ``program`` over ``invocations`` (one per x index; a second axis past 65535 groups)."""
    groups = -(-invocations // LOCAL_SIZE)
    if groups == 0:
        return
    columns = min(groups, MAX_GROUPS)
    program.run(columns, -(-groups // columns))


def draw_barriers(ctx: moderngl.Context) -> int:
    """Barrier bits that make compute writes visible to draws and to buffer/texture reads."""
    return (
        ctx.VERTEX_ATTRIB_ARRAY_BARRIER_BIT
        | ctx.TEXTURE_FETCH_BARRIER_BIT
        | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT
        | ctx.BUFFER_UPDATE_BARRIER_BIT
        | ctx.TEXTURE_UPDATE_BARRIER_BIT
        | ctx.SHADER_STORAGE_BARRIER_BIT
    )

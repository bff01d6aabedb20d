#version 330
// Mesh surface: base colour x vertex colour x tint (x base-colour texture), lit, plus the
// material's emitted light (x emissive texture), which no light changes; written as sRGB.
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
in vec2 v_uv;
#ifdef EMISSIVE_UV                // the emissive texture's own UVs (EMISSIVE_TEXTURE's variant)
in vec2 v_emissive_uv;
#define EMISSIVE_UVS v_emissive_uv
#else                            // the base colour texture's: no varying of its own to interpolate
#define EMISSIVE_UVS v_uv
#endif
flat in float v_facing;          // -1 where the instance's model matrix mirrors

uniform vec4 u_base_color;       // linear RGBA
uniform bool u_has_texture;
uniform sampler2D u_texture;     // sRGB-encoded RGBA8
uniform ivec2 u_wrap;            // per axis: 0 repeat, 1 clamp to edge, 2 mirrored repeat
uniform int u_alpha_mode;        // 0 opaque, 1 mask, 2 blend
uniform float u_alpha_cutoff;
uniform int u_cull;              // 0 none, 1 back faces, 2 front faces: where instances differ
                                 // in winding (mirrored or not), culled here, not in GL
uniform bool u_flat_shading;     // flat normals on a mesh that deforms: each pixel's own face normal
uniform vec3 u_emissive;         // linear RGB emitted (glTF emissiveFactor x emissiveStrength)
// Program variants (Renderer.program_for), not a uniform: llvmpipe runs both sides of a branch
// under masks, so every mesh would have paid for sampling a texture that only some have.
#ifdef EMISSIVE_TEXTURE
uniform sampler2D u_emissive_texture;  // sRGB-encoded RGBA8
uniform ivec2 u_emissive_wrap;   // as u_wrap, for the emissive texture
#endif

out vec4 f_color;

#include "lighting.glsl"

// glTF's wrap modes: the texture repeats or clamps to its edge texels itself (gpu_mesh sets
// it per axis); mirrored repeat is folded into [0, 1] here and then clamped by the texture. The
// texture is sampled with the derivatives of the unfolded coordinates: those of the folded ones
// nearly stand still where they turn back, and the finest mipmap drew lines along the folds.
float wrap(float coordinate, int mode) {
    if (mode == 2) {
        return 1.0 - abs(mod(coordinate, 2.0) - 1.0);
    }
    return coordinate;
}

vec2 wrap_uv(vec2 uv, ivec2 modes) {
    return vec2(wrap(uv.x, modes.x), wrap(uv.y, modes.y));
}

void main() {
    vec2 uv_dx = dFdx(v_uv);  // before any discard: derivatives need the whole pixel quad
    vec2 uv_dy = dFdy(v_uv);
    vec3 face = cross(dFdx(v_world), dFdy(v_world));  // (GLSL leaves them undefined after one)
    vec3 emission = u_emissive;  // glTF: emissive texture x factor, added after lighting
#ifdef EMISSIVE_TEXTURE  // before any discard, as the derivatives need
    vec2 emissive_uv = EMISSIVE_UVS;
    emission *= textureGrad(
        u_emissive_texture, wrap_uv(emissive_uv, u_emissive_wrap), dFdx(emissive_uv), dFdy(emissive_uv)
    ).rgb;  // sRGB: GL decodes to linear
#endif
    bool front = gl_FrontFacing == (v_facing > 0.0);  // the geometric front, mirrored or not
    if ((u_cull == 1 && !front) || (u_cull == 2 && front)) {
        discard;
    }
    vec4 albedo = u_base_color * v_color;
    if (u_has_texture) {
        albedo *= textureGrad(u_texture, wrap_uv(v_uv, u_wrap), uv_dx, uv_dy);  // sRGB: GL decodes to linear
    }
    if (u_alpha_mode == 1 && albedo.a < u_alpha_cutoff) {
        discard;
    }
    float alpha = u_alpha_mode == 2 ? albedo.a : 1.0;
    vec3 normal = front ? v_normal : -v_normal;
    if (u_flat_shading) {
        // The triangle's normal where it is now (morphed, skinned), from how its surface runs
        // across the screen (``face``): toward the viewer, as the visible side's normal is.
        if (dot(face, face) > 0.0) {
            normal = face;
        }
    }
    // Without emission u_emissive is 0 and the sum is the lit colour exactly.
    f_color = vec4(linear_to_srgb(shade(albedo.rgb, normal, v_world, 48.0, 0.25) + emission), alpha);
}

#version 330
// Mesh surface: base colour x vertex colour x tint (x base-colour texture), lit, written as sRGB.
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
in vec2 v_uv;

uniform vec4 u_base_color;       // linear RGBA
uniform bool u_has_texture;
uniform sampler2D u_texture;     // sRGB-encoded RGBA8

out vec4 f_color;

#include "lighting.glsl"

void main() {
    vec4 albedo = u_base_color * v_color;
    if (u_has_texture) {
        vec4 texel = texture(u_texture, v_uv);
        albedo *= vec4(srgb_to_linear(texel.rgb), texel.a);
    }
    vec3 normal = gl_FrontFacing ? v_normal : -v_normal;
    f_color = vec4(linear_to_srgb(shade(albedo.rgb, normal, v_world, 48.0, 0.25)), albedo.a);
}

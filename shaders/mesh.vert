#version 330
// Instanced mesh: one draw call draws every instance; each instance brings its model matrix
// (column-major, from the per-instance buffer) and a tint.
in vec3 in_position;
in vec3 in_normal;
in vec4 in_color;
in vec2 in_uv;
in mat4 in_model;
in vec4 in_tint;

uniform mat4 u_view_projection;

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;
out vec2 v_uv;

#include "morph.glsl"

void main() {
    vec3 position = in_position;
    vec3 normal = in_normal;
    apply_morph_targets(position, normal);
    vec4 world = in_model * vec4(position, 1.0);
    v_world = world.xyz;
    v_normal = transpose(inverse(mat3(in_model))) * normal;
    v_color = in_color * in_tint;
    v_uv = in_uv;
    gl_Position = u_view_projection * world;
}

#version 330
// Instanced mesh: one draw call draws every instance; each instance brings its model matrix
// (its top three rows, from the per-instance buffer) and a tint.
in vec3 in_position;
in vec3 in_normal;
in vec4 in_color;
in vec2 in_uv;
in vec4 in_row0;  // the model matrix's top three rows (it is affine)
in vec4 in_row1;
in vec4 in_row2;
in vec4 in_tint;

uniform mat4 u_view_projection;

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;
out vec2 v_uv;
#ifdef EMISSIVE_UV  // the emissive texture's own UVs (MeshData.emissive_uvs; else it reads v_uv)
in vec2 in_emissive_uv;
out vec2 v_emissive_uv;
#endif
flat out float v_facing;  // 1, or -1 where the model matrix mirrors (its front faces turn clockwise)

#include "morph.glsl"
#include "normals.glsl"

// The instance's model matrix from its three stored rows.
mat4 instance_model() {
    return transpose(mat4(in_row0, in_row1, in_row2, vec4(0.0, 0.0, 0.0, 1.0)));
}

void main() {
    vec3 position = in_position;
    vec3 normal = in_normal;
    apply_morph_targets(position, normal);
    mat4 model = instance_model();
    vec4 world = model * vec4(position, 1.0);
    v_world = world.xyz;
    v_normal = world_normal(mat3(model), normal);
    v_color = in_color * in_tint;
    v_uv = in_uv;
#ifdef EMISSIVE_UV
    v_emissive_uv = in_emissive_uv;
#endif
    v_facing = determinant(mat3(model)) < 0.0 ? -1.0 : 1.0;
    gl_Position = u_view_projection * world;
}

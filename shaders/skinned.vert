#version 330
// Skinned, instanced mesh (linear-blend skinning). Every instance's joint palette sits in one
// RGBA32F texture: matrix j of instance i is the 4 texels (columns) starting at
// (i * u_joint_count + j) * 4, laid out in rows as wide as the texture. The per-instance
// model matrix is the instance's placement (glTF ignores the mesh node's own transform); the
// palette holds the joints' matrices in that frame and, last, the mesh node's, which vertices
// no joint moves follow.
in vec3 in_position;
in vec3 in_normal;
in vec4 in_color;
in vec2 in_uv;
in uvec4 in_joints;
in vec4 in_weights;
in vec4 in_row0;  // the model matrix's top three rows (it is affine)
in vec4 in_row1;
in vec4 in_row2;
in vec4 in_tint;

uniform mat4 u_view_projection;
uniform sampler2D u_palette;
uniform int u_joint_count;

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

vec4 palette_texel(int index) {
    int width = textureSize(u_palette, 0).x;
    return texelFetch(u_palette, ivec2(index % width, index / width), 0);
}

mat4 joint_matrix(uint joint) {
    int base = (gl_InstanceID * u_joint_count + int(joint)) * 4;
    return mat4(palette_texel(base), palette_texel(base + 1), palette_texel(base + 2), palette_texel(base + 3));
}

void main() {
    // Weights divided by their sum: its float32 rounding (1e-7 off on a hundred of CesiumMan's
    // vertices) must not carry a share of the mesh node's matrix, which can stand far out.
    float total = dot(in_weights, vec4(1.0));
    mat4 skin = total > 0.0
        ? (in_weights.x * joint_matrix(in_joints.x) + in_weights.y * joint_matrix(in_joints.y)
           + in_weights.z * joint_matrix(in_joints.z) + in_weights.w * joint_matrix(in_joints.w)) / total
        : joint_matrix(uint(u_joint_count - 1));  // no joint moves it: it follows the mesh node
    mat4 model = instance_model() * skin;
    vec3 position = in_position;
    vec3 normal = in_normal;
    apply_morph_targets(position, normal);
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

// Morph targets: vertex v's displacement for target t is at texel (v * u_morph_count + t) * 2
// (position) and the next texel (normal) of u_morph_targets; instance i's weight for target t
// is texel i * u_morph_count + t of u_morph_weights. Both textures are RGBA32F, rows of
// as many texels as the texture is wide. glTF applies morph targets before skinning.
uniform int u_morph_count;
uniform sampler2D u_morph_targets;
uniform sampler2D u_morph_weights;

vec4 morph_texel(sampler2D data, int index) {
    int width = textureSize(data, 0).x;
    return texelFetch(data, ivec2(index % width, index / width), 0);
}

void apply_morph_targets(inout vec3 position, inout vec3 normal) {
    for (int target = 0; target < u_morph_count; ++target) {
        float weight = morph_texel(u_morph_weights, gl_InstanceID * u_morph_count + target).x;
        int base = (gl_VertexID * u_morph_count + target) * 2;
        position += weight * morph_texel(u_morph_targets, base).xyz;
        normal += weight * morph_texel(u_morph_targets, base + 1).xyz;
    }
}

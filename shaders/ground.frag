#version 330
// Checker or grid ground, lit like the meshes, fading into the background towards its edges.
in vec3 v_world;
uniform vec3 u_color_a;          // linear RGB
uniform vec3 u_color_b;          // linear RGB
uniform float u_cell;            // checker square / grid spacing in world units
uniform int u_pattern;           // 0 checker, 1 grid
uniform float u_half_size;
uniform vec2 u_center;
uniform vec3 u_background;       // linear RGB
out vec4 f_color;

#include "lighting.glsl"

void main() {
    vec2 cell = v_world.xz / u_cell;
    vec3 albedo;
    if (u_pattern == 0) {
        float parity = mod(floor(cell.x) + floor(cell.y), 2.0);
        albedo = mix(u_color_a, u_color_b, parity);
    } else {
        vec2 distance_to_line = abs(fract(cell - 0.5) - 0.5) / fwidth(cell);
        float line = 1.0 - min(min(distance_to_line.x, distance_to_line.y), 1.0);
        albedo = mix(u_color_a, u_color_b, line);
    }
    vec3 lit = shade(albedo, vec3(0.0, 1.0, 0.0), v_world, 16.0, 0.05);
    // A square: the fade follows the nearer edge (by radius the corners and the middle of the
    // edges were background, a disc of the square's width showing).
    vec2 offset = abs(v_world.xz - u_center);
    float fade = smoothstep(0.6, 1.0, max(offset.x, offset.y) / u_half_size);
    f_color = vec4(linear_to_srgb(mix(lit, u_background, fade)), 1.0);
}

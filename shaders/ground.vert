#version 330
// The ground: a square on y = u_height centred under the scene.
in vec2 in_position;  // unit square corners in [-1, 1]
uniform float u_half_size;
uniform vec2 u_center;
uniform float u_height;
uniform mat4 u_view_projection;
out vec3 v_world;

void main() {
    v_world = vec3(u_center.x + in_position.x * u_half_size, u_height, u_center.y + in_position.y * u_half_size);
    gl_Position = u_view_projection * vec4(v_world, 1.0);
}

#version 330
// The ground: a square on y = 0 centred under the scene.
in vec2 in_position;  // unit square corners in [-1, 1]
uniform float u_half_size;
uniform vec2 u_center;
uniform mat4 u_view_projection;
out vec3 v_world;

void main() {
    v_world = vec3(u_center.x + in_position.x * u_half_size, 0.0, u_center.y + in_position.y * u_half_size);
    gl_Position = u_view_projection * vec4(v_world, 1.0);
}

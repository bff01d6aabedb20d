// Shared lighting: the sRGB encoding of the output and Blinn-Phong with up to MAX_LIGHTS directional
// lights + ambient (renderer.MAX_DIRECTIONAL_LIGHTS is the same number).
const int MAX_LIGHTS = 4;
uniform vec3 u_light_directions[MAX_LIGHTS];  // direction each light travels (unit)
uniform vec3 u_light_colors[MAX_LIGHTS];      // linear RGB times intensity
uniform int u_light_count;
uniform vec3 u_ambient;                       // linear RGB times intensity
uniform vec3 u_eye;

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

// One directional light's diffuse and highlight on a surface (its albedo, normal, view vector).
vec3 directional(int i, vec3 albedo, vec3 n, vec3 v, float shininess, float specular) {
    vec3 l = -u_light_directions[i];
    float diffuse = max(dot(n, l), 0.0);
    vec3 h = normalize(l + v);
    float highlight = diffuse > 0.0 ? pow(max(dot(n, h), 0.0), shininess) * specular : 0.0;
    return (albedo * diffuse + highlight) * u_light_colors[i];
}

vec3 shade(vec3 albedo, vec3 normal, vec3 world, float shininess, float specular) {
    vec3 n = normalize(normal);
    vec3 v = normalize(u_eye - world);
    // The first light outside the loop: most scenes have one, and llvmpipe runs a loop with a
    // uniform bound far slower than straight code.
    vec3 lit = albedo * u_ambient + directional(0, albedo, n, v, shininess, specular);
    for (int i = 1; i < u_light_count; ++i) {
        lit += directional(i, albedo, n, v, shininess, specular);
    }
    return lit;
}

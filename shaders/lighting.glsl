// Shared lighting: sRGB transfer functions and Blinn-Phong with one directional light + ambient.
uniform vec3 u_light_direction;  // direction the light travels (unit)
uniform vec3 u_light_color;      // linear RGB times intensity
uniform vec3 u_ambient;          // linear RGB times intensity
uniform vec3 u_eye;

vec3 srgb_to_linear(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

vec3 shade(vec3 albedo, vec3 normal, vec3 world, float shininess, float specular) {
    vec3 n = normalize(normal);
    vec3 l = -u_light_direction;
    float diffuse = max(dot(n, l), 0.0);
    vec3 v = normalize(u_eye - world);
    vec3 h = normalize(l + v);
    float highlight = diffuse > 0.0 ? pow(max(dot(n, h), 0.0), shininess) * specular : 0.0;
    return albedo * (u_ambient + u_light_color * diffuse) + u_light_color * highlight;
}

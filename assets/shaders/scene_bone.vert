#version 330 core
// Instanced tapered cylinders between two joints of one figure (the limbs); the joint
// spheres close their ends, so together they read as capsules.
uniform mat4 u_view_projection;
uniform vec3 u_eye;
uniform vec3 u_joints[24];
uniform float u_alpha[24];
uniform vec4 u_tint;
uniform float u_tint_mix;
uniform float u_radius_scale;
uniform float u_emissive;
uniform vec3 u_light;

in vec3 in_position;        // (cos, sin, t): a unit cylinder along t in 0..1
in ivec2 in_joints;         // from joint, to joint
in vec2 in_radii;           // radius at each end
in vec3 in_colour;

out vec4 v_colour;

void main() {
    vec3 a = u_joints[in_joints.x];
    vec3 b = u_joints[in_joints.y];
    vec3 axis = b - a;
    float len = length(axis);
    vec3 w = len > 1e-6 ? axis / len : vec3(0.0, 1.0, 0.0);
    vec3 helper = abs(w.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 u = normalize(cross(helper, w));
    vec3 v = cross(w, u);
    vec3 normal = u * in_position.x + v * in_position.y;
    float radius = mix(in_radii.x, in_radii.y, in_position.z) * u_radius_scale;
    vec3 world = a + axis * in_position.z + normal * radius;
    gl_Position = u_view_projection * vec4(world, 1.0);
    vec3 base = mix(in_colour, u_tint.rgb, u_tint_mix);
    float diffuse = max(dot(normal, u_light), 0.0);
    float facing = max(dot(normal, normalize(u_eye - world)), 0.0);
    float rim = (1.0 - facing) * (1.0 - facing) * 0.35;
    vec3 lit = base * (0.38 + 0.62 * diffuse) + vec3(rim);
    float alpha = min(u_alpha[in_joints.x], u_alpha[in_joints.y]);
    v_colour = vec4(mix(lit, base, u_emissive), u_tint.a * alpha);
}

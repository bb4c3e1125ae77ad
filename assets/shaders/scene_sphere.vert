#version 330 core
// Joint spheres of one figure. The figure's joints are uniforms (display space, metres);
// each sphere's vertices carry its joint, radius and base colour.
uniform mat4 u_view_projection;
uniform vec3 u_eye;
uniform vec3 u_joints[24];
uniform float u_alpha[24];
uniform vec4 u_tint;        // rgb mixed over the base colour by u_tint_mix; a: figure alpha
uniform float u_tint_mix;
uniform float u_radius_scale;
uniform float u_emissive;   // 0 lit, 1 flat bright
uniform vec3 u_light;       // towards the light, unit

in vec3 in_position;        // on the unit sphere: also the normal
in int in_joint;
in float in_radius;
in vec3 in_colour;

out vec4 v_colour;

void main() {
    vec3 world = u_joints[in_joint] + in_position * (in_radius * u_radius_scale);
    gl_Position = u_view_projection * vec4(world, 1.0);
    vec3 base = mix(in_colour, u_tint.rgb, u_tint_mix);
    float diffuse = max(dot(in_position, u_light), 0.0);
    float facing = max(dot(in_position, normalize(u_eye - world)), 0.0);
    float rim = (1.0 - facing) * (1.0 - facing) * 0.35;
    vec3 lit = base * (0.38 + 0.62 * diffuse) + vec3(rim);
    v_colour = vec4(mix(lit, base, u_emissive), u_tint.a * u_alpha[in_joint]);
}

#version 330 core
uniform vec3 u_centre_colour;
uniform vec3 u_edge_colour;
uniform vec3 u_rim_colour;
in vec2 v_unit;
out vec4 f_colour;

void main() {
    float r = length(v_unit);
    if (r > 1.0) discard;
    vec3 floor_colour = mix(u_centre_colour, u_edge_colour, smoothstep(0.0, 0.97, r));
    f_colour = vec4(mix(floor_colour, u_rim_colour, smoothstep(0.955, 0.985, r)), 1.0);
}

#version 330 core
// The stage's look, from the squared radius alone and with its colours as constants:
// llvmpipe pays for every operation (a uniform's load too) on every pixel of the stage, the
// biggest thing in the picture.
const vec3 CENTRE = vec3(0.31, 0.31, 0.42);
const vec3 EDGE = vec3(0.15, 0.15, 0.24);
const vec3 RIM = vec3(0.45, 0.55, 0.85);
in vec2 v_unit;
out vec4 f_colour;

void main() {
    float r2 = dot(v_unit, v_unit);
    if (r2 > 1.0) discard;
    f_colour = vec4(mix(mix(CENTRE, EDGE, r2), RIM, clamp((r2 - 0.9) * 25.0, 0.0, 1.0)), 1.0);
}

#version 330 core
in vec2 v_uv;
in float v_alpha;
out vec4 f_colour;

void main() {
    float r2 = dot(v_uv, v_uv);
    if (r2 >= 1.0) discard;
    float falloff = (1.0 - r2) * (1.0 - r2);
    f_colour = vec4(0.0, 0.0, 0.0, v_alpha * falloff);
}

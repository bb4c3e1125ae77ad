#version 330 core
in vec2 v_uv;
in vec4 v_colour;
in float v_life;
out vec4 f_colour;

void main() {
    float r = length(v_uv);
    if (r >= 1.0) discard;
    float width = 0.16 + 0.1 * v_life;
    float ring = clamp(1.0 - abs(r - (1.0 - width)) / width, 0.0, 1.0);
    float alpha = v_colour.a * max(ring, 0.25 * (1.0 - r));
    if (alpha < 0.01) discard;
    f_colour = vec4(v_colour.rgb, alpha);
}

#version 330
in vec2 v_edge;
flat in vec4 v_colour;
out vec4 f_colour;

void main() {
    f_colour = vec4(v_colour.rgb, v_colour.a * clamp(v_edge.y + 0.5 - abs(v_edge.x), 0.0, 1.0));
}

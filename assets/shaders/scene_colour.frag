#version 330 core
// The colour the vertex stage worked out (lighting per vertex keeps llvmpipe's per-pixel
// work to one write).
in vec4 v_colour;
out vec4 f_colour;

void main() {
    f_colour = v_colour;
}

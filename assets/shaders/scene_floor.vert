#version 330 core
// The stage: a flat mesh on the floor (Y = 0) with its colours in the vertices.
uniform mat4 u_view_projection;
in vec3 in_position;
in vec4 in_colour;
out vec4 v_colour;

void main() {
    gl_Position = u_view_projection * vec4(in_position, 1.0);
    v_colour = in_colour;
}

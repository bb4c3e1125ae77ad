#version 330
// The 2D layer's lines and discs, with one pixel of antialiasing at their edge: in_edge.x is a
// corner's distance from the centre line (or the centre), in_edge.y where the edge is (half the
// width, or the radius), in pixels.
uniform vec2 u_size;

in vec2 in_position;
in vec2 in_edge;
in vec4 in_colour;

out vec2 v_edge;
flat out vec4 v_colour;

void main() {
    gl_Position = vec4(in_position.x / u_size.x * 2.0 - 1.0,
                       1.0 - in_position.y / u_size.y * 2.0, 0.0, 1.0);
    v_edge = in_edge;
    v_colour = in_colour;
}

#version 330
// The 2D layer's plain shapes (clonemotion/render/overlay.py): pixel coordinates, origin at the
// top left, for a picture of u_size pixels. The colour is flat: nothing to interpolate.
uniform vec2 u_size;

in vec2 in_position;  // pixels
in vec4 in_colour;    // straight-alpha RGBA

flat out vec4 v_colour;

void main() {
    gl_Position = vec4(in_position.x / u_size.x * 2.0 - 1.0,
                       1.0 - in_position.y / u_size.y * 2.0, 0.0, 1.0);
    v_colour = in_colour;
}

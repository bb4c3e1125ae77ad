#version 330 core
// The stage: one quad on the floor (Y = 0) around the stage's ellipse; the fragment stage
// shapes and shades it (two large triangles are what a tiled software rasteriser does best).
uniform mat4 u_view_projection;
uniform vec2 u_radii;       // the ellipse's half-axes along X and Z, metres
in vec2 in_corner;          // -1..1
out vec2 v_unit;            // position on the floor in ellipse radii

void main() {
    gl_Position = u_view_projection * vec4(in_corner.x * u_radii.x, 0.0, in_corner.y * u_radii.y, 1.0);
    v_unit = in_corner;
}

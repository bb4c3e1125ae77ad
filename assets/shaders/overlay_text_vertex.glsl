#version 330
// The 2D layer's text: quads of the text atlas (a texture array; v = 0 at a layer's top row),
// tinted by a flat colour (its alpha fades the string).
uniform vec2 u_size;

in vec2 in_position;
in vec3 in_uv;        // atlas u, v and layer
in vec4 in_colour;

out vec2 v_uv;
flat out float v_layer;
flat out vec4 v_colour;

void main() {
    gl_Position = vec4(in_position.x / u_size.x * 2.0 - 1.0,
                       1.0 - in_position.y / u_size.y * 2.0, 0.0, 1.0);
    v_uv = in_uv.xy;
    v_layer = in_uv.z;
    v_colour = in_colour;
}

#version 330
// NEAREST, no mipmaps: text is drawn at whole pixels, one texel per pixel.
uniform sampler2DArray u_atlas;

in vec2 v_uv;
flat in float v_layer;
flat in vec4 v_colour;
out vec4 f_colour;

void main() {
    f_colour = v_colour * texture(u_atlas, vec3(v_uv, v_layer));
}

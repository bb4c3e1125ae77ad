#version 330 core
// Judgement flashes: camera-facing rings at a joint that grow and fade over their life.
uniform mat4 u_view_projection;
uniform vec3 u_camera_right;
uniform vec3 u_camera_up;

in vec2 in_corner;          // -1..1
in vec3 in_centre;
in vec3 in_colour;
in float in_life;           // 0 when made .. 1 when gone

out vec2 v_uv;
out vec4 v_colour;
out float v_life;

void main() {
    float grow = 1.0 - (1.0 - in_life) * (1.0 - in_life);
    float radius = 0.07 + 0.23 * grow;
    vec3 world = in_centre + (u_camera_right * in_corner.x + u_camera_up * in_corner.y) * radius;
    gl_Position = u_view_projection * vec4(world, 1.0);
    v_uv = in_corner;
    v_colour = vec4(in_colour, 1.0 - in_life);
    v_life = in_life;
}

#version 330 core
// Blob shadows: a soft disc on the floor under each joint and each bone's middle, wider and
// fainter the higher the point is above the floor.
uniform mat4 u_view_projection;
uniform vec3 u_joints[24];
uniform float u_alpha[24];
uniform float u_strength;

in vec2 in_corner;          // -1..1
in ivec2 in_joints;         // the point is midway between them (the same joint twice: it)
in float in_size;

out vec2 v_uv;
out float v_alpha;

void main() {
    vec3 point = 0.5 * (u_joints[in_joints.x] + u_joints[in_joints.y]);
    float height = max(point.y, 0.0);
    float radius = in_size * (1.0 + 0.6 * height);
    vec3 world = vec3(point.x + in_corner.x * radius, 0.002, point.z + in_corner.y * radius);
    gl_Position = u_view_projection * vec4(world, 1.0);
    v_uv = in_corner;
    float joint_alpha = min(u_alpha[in_joints.x], u_alpha[in_joints.y]);
    v_alpha = u_strength * joint_alpha / (1.0 + 1.2 * height);
}

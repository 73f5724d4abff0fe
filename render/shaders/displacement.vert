#version 330
// Displacement mapping: each vertex moves along its normal by the height map, p' = p + n * h(u, v) * k_h.
#include "height.glsl"
uniform mat4 u_model;
uniform mat4 u_view_projection;
uniform float u_height_scaling;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_tangent;

out vec4 v_position;
out vec4 v_normal;
out vec2 v_uv;
out vec4 v_tangent;

void main() {
  vec3 normal = normalize(mat3(u_model) * in_normal);
  vec4 position = u_model * vec4(in_position, 1.0);
  v_position = vec4(position.xyz + normal * h(in_uv) * u_height_scaling, 1.0);
  v_normal = vec4(normal, 0.0);
  v_uv = in_uv;
  v_tangent = vec4(normalize(mat3(u_model) * in_tangent.xyz), in_tangent.w);
  gl_Position = u_view_projection * v_position;
}

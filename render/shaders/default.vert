#version 330
// Shared vertex shader: world-space position, normal, uv and tangent for the fragment shaders.
uniform mat4 u_model;
uniform mat4 u_view_projection;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_tangent;  // xyz along u, w = handedness of the uv frame

out vec4 v_position;
out vec4 v_normal;
out vec2 v_uv;
out vec4 v_tangent;

void main() {
  v_position = u_model * vec4(in_position, 1.0);
  v_normal = vec4(normalize(mat3(u_model) * in_normal), 0.0);
  v_uv = in_uv;
  v_tangent = vec4(normalize(mat3(u_model) * in_tangent.xyz), in_tangent.w);
  gl_Position = u_view_projection * v_position;
}

#version 330
// Bump mapping: the height map's slope tilts the normal in the tangent frame (TBN), then Blinn-Phong.
//   dU = (h(u + 1/w, v) - h(u, v)) k_h k_n,  dV = (h(u, v + 1/h) - h(u, v)) k_h k_n,  n_o = (-dU, -dV, 1)
// Displacement uses this fragment shader too, after its vertex shader has moved the surface.
#include "lighting.glsl"
#include "height.glsl"
uniform vec4 u_color;
uniform float u_normal_scaling;
uniform float u_height_scaling;

in vec4 v_position;
in vec4 v_normal;
in vec2 v_uv;
in vec4 v_tangent;
out vec4 out_color;

void main() {
  vec3 n = normalize(v_normal.xyz);
  vec3 t = normalize(v_tangent.xyz - n * dot(n, v_tangent.xyz));
  vec3 b = cross(n, t) * v_tangent.w;
  float here = h(v_uv);
  float k = u_height_scaling * u_normal_scaling;
  float dU = (h(v_uv + vec2(1.0 / u_texture_2_size.x, 0.0)) - here) * k;
  float dV = (h(v_uv + vec2(0.0, 1.0 / u_texture_2_size.y)) - here) * k;
  vec3 bumped = normalize(mat3(t, b, n) * vec3(-dU, -dV, 1.0));
  out_color = vec4(blinn_phong(v_position.xyz, bumped, u_color.rgb), 1.0);
}

#version 330
// Lambert: kd (I / r^2) max(0, n . l), r the distance to the light.
uniform vec3 u_light_pos;
uniform vec3 u_light_intensity;
uniform vec4 u_color;
uniform float u_kd;

in vec4 v_position;
in vec4 v_normal;
out vec4 out_color;

void main() {
  vec3 to_light = u_light_pos - v_position.xyz;
  float r2 = dot(to_light, to_light);
  float cosine = max(0.0, dot(normalize(v_normal.xyz), to_light * inversesqrt(r2)));
  out_color = vec4(u_color.rgb * u_kd * (u_light_intensity / r2) * cosine, 1.0);
}

#version 330
// The colliders' own material, whatever shader the cloth is drawn with: matte clay, lit from both sides (a
// plane's or an open mesh's back face is seen too), so a sphere, a plane or a mesh never reads as more cloth.
uniform vec3 u_light_pos;
uniform vec3 u_light_intensity;
uniform vec3 u_ambient_intensity;
uniform vec4 u_color;

in vec4 v_position;
in vec4 v_normal;
out vec4 out_color;

void main() {
  vec3 to_light = u_light_pos - v_position.xyz;
  float r2 = dot(to_light, to_light);
  float cosine = abs(dot(normalize(v_normal.xyz), to_light * inversesqrt(r2)));
  vec3 light = 0.3 * u_ambient_intensity + 0.9 * (u_light_intensity / r2) * cosine;
  out_color = vec4(u_color.rgb * light, 1.0);
}

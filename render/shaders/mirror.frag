#version 330
// A perfect mirror: the eye ray reflected about the normal looks up the environment cube map.
uniform vec3 u_cam_pos;
uniform samplerCube u_texture_cubemap;
uniform mat3 u_cubemap_rotation;  // world direction -> the cube map's frame (turns the environment)

in vec4 v_position;
in vec4 v_normal;
out vec4 out_color;

void main() {
  vec3 to_eye = normalize(u_cam_pos - v_position.xyz);
  vec3 incoming = reflect(-to_eye, normalize(v_normal.xyz));
  out_color = vec4(texture(u_texture_cubemap, u_cubemap_rotation * incoming).rgb, 1.0);
}

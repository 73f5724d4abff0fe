#version 330
// The colour texture at the surface's uv, tinted by u_color.
uniform sampler2D u_texture_1;
uniform vec4 u_color;

in vec2 v_uv;
out vec4 out_color;

void main() {
  out_color = vec4(texture(u_texture_1, v_uv).rgb * u_color.rgb, 1.0);
}

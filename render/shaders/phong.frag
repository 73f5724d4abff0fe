#version 330
// Blinn-Phong shading of the surface colour.
#include "lighting.glsl"
uniform vec4 u_color;

in vec4 v_position;
in vec4 v_normal;
out vec4 out_color;

void main() {
  out_color = vec4(blinn_phong(v_position.xyz, normalize(v_normal.xyz), u_color.rgb), 1.0);
}

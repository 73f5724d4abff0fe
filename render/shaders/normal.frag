#version 330
// The normal as a colour: (n + 1) / 2.
in vec4 v_normal;
out vec4 out_color;

void main() {
  out_color = vec4((normalize(v_normal.xyz) + 1.0) / 2.0, 1.0);
}

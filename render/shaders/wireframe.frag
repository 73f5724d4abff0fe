#version 330
// Lines in one flat colour per draw (one draw per spring kind).
uniform vec4 u_color;
out vec4 out_color;

void main() {
  out_color = u_color;
}

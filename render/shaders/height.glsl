// The height map, h(u, v) in [0, 1], from its red channel.
uniform sampler2D u_texture_2;
uniform vec2 u_texture_2_size;

float h(vec2 uv) {
  return textureLod(u_texture_2, uv, 0.0).r;
}

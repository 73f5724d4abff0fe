// Blinn-Phong for one point light: L = ka Ia + kd (I/r^2) max(0, n.l) + ks (I/r^2) max(0, n.h)^p.
// The ambient and diffuse terms take the surface colour; zero a coefficient to see the other terms alone.
uniform vec3 u_cam_pos;
uniform vec3 u_light_pos;
uniform vec3 u_light_intensity;
uniform vec3 u_ambient_intensity;
uniform float u_ka;
uniform float u_kd;
uniform float u_ks;
uniform float u_shininess;

vec3 blinn_phong(vec3 position, vec3 normal, vec3 albedo) {
  vec3 to_light = u_light_pos - position;
  float r2 = dot(to_light, to_light);
  vec3 l = to_light * inversesqrt(r2);
  vec3 v = normalize(u_cam_pos - position);
  vec3 half_vector = normalize(l + v);
  vec3 irradiance = u_light_intensity / r2;
  vec3 ambient = u_ka * u_ambient_intensity;
  vec3 diffuse = u_kd * irradiance * max(0.0, dot(normal, l));
  vec3 specular = u_ks * irradiance * pow(max(0.0, dot(normal, half_vector)), u_shininess);
  return albedo * (ambient + diffuse) + specular;
}

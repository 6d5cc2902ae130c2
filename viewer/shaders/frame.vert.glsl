#version 330 core
// The frame as one textured quad placed at u_rect (x0, y0, x1, y1 in normalised device
// coordinates); no vertex buffer, corners from gl_VertexID (a triangle strip of four).
uniform vec4 u_rect;
out vec2 v_uv;
void main() {
  vec2 corner = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
  // Image rows run top to bottom, texture rows bottom to top.
  v_uv = vec2(corner.x, 1.0 - corner.y);
  gl_Position = vec4(mix(u_rect.xy, u_rect.zw, corner), 0.0, 1.0);
}

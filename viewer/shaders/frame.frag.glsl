#version 330 core
// The texture already holds display-referred 8-bit sRGB (DisplayTransform::to_rgba8, the same
// transform as `vlight render`'s PNGs): shown as it is.
uniform sampler2D u_frame;
in vec2 v_uv;
out vec4 o_color;
void main() { o_color = vec4(texture(u_frame, v_uv).rgb, 1.0); }

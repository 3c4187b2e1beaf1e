// The G-buffer targets every screen-space include reads, and the frame size, declared once.
uniform sampler2D u_depth;
uniform usampler2D u_normal_material;
uniform vec2 u_size;

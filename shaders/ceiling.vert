// bench ceiling: each splat's screen quad (the centre and 3-sigma bound splat_quad.vert draws),
// expanded from one instance with nothing else per vertex or fragment: the cheapest way to draw
// it.
uniform vec2 viewport_px;

in vec2 in_center_px;       // GL window coordinates
in vec2 in_half_extent_px;

void main() {
    vec2 side = vec2(gl_VertexID & 1, gl_VertexID >> 1) * 2.0 - 1.0;
    vec2 px = in_center_px + side * in_half_extent_px;
    gl_Position = vec4(2.0 * px / viewport_px - 1.0, 0.0, 1.0);
}

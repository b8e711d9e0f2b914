// Emits the screen-aligned quad of each visible splat's conservative 3-sigma bound and hands the
// splat's parameters to the fragment stage unchanged.
#include "common.glsl"

layout(points) in;
layout(triangle_strip, max_vertices = 4) out;

in SplatFragmentInputs vs_splat[];
in SplatQuadInputs vs_quad[];

flat out SplatFragmentInputs fs_splat;

void main() {
    if (vs_quad[0].visible < 0.5) return;
    for (int corner = 0; corner < 4; ++corner) {
        vec2 side = vec2(corner & 1, corner >> 1) * 2.0 - 1.0;
        vec2 px = vs_splat[0].center_px + side * vs_quad[0].half_extent_px;
        gl_Position = vec4(2.0 * px / viewport_px - 1.0, 0.0, 1.0);
        fs_splat = vs_splat[0];
        EmitVertex();
    }
    EndPrimitive();
}

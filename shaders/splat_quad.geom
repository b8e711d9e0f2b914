// Emits the screen quad of each splat splat_quad.vert passes on: the conservative bound (disc +
// 3 sigmas) at window depth MASK_VISIBILITY_QUAD_DEPTH, which the peel mask's depth test
// compares (dofsplat.constants MASK_*); the fragments get the splat's SplatFragmentInputs
// unchanged (splat_fragment.glsl).
#include "common.glsl"

layout(points) in;
layout(triangle_strip, max_vertices = 4) out;

in SplatFragmentInputs vs_splat[];
in SplatPlaneInputs vs_plane[];
in vec2 vs_half_extent_px[];
in float vs_drawn[];

flat out SplatFragmentInputs fs_splat;
flat out SplatPlaneInputs fs_plane;

void main() {
    if (vs_drawn[0] < 0.5) return;
    for (int corner = 0; corner < 4; ++corner) {
        vec2 side = vec2(corner & 1, corner >> 1) * 2.0 - 1.0;
        vec2 px = vs_splat[0].center_px + side * vs_half_extent_px[0];
        gl_Position = vec4(2.0 * px / viewport_px - 1.0, 2.0 * MASK_VISIBILITY_QUAD_DEPTH - 1.0,
                           1.0);
        fs_splat = vs_splat[0];
        fs_plane = vs_plane[0];
        EmitVertex();
    }
    EndPrimitive();
}

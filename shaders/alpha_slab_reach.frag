// The widest disc of each tile of a slab level's sources (AlphaPass, before the level's
// gather; an optimisation without a twin: the image is the same): per tile of
// ALPHA_SLAB_REACH_TILE texels a side, the largest radius (texels) of a prepared source, 0 for
// a tile that spreads nothing (alpha_slab_prepare.frag writes radius 0 where a texel spreads
// nothing). alpha_slab_gather.frag reaches only as far as the tiles around its texel need.
#include "disc_gather.glsl"

uniform sampler2D prepared_depth;  // (k sum A z, k sum A t, radius in texels, 0)

layout(location = 0) out vec4 out_reach;

void main() {
    out_reach = vec4(largest_in_tile(prepared_depth, ivec2(gl_FragCoord.xy),
                                     ALPHA_SLAB_REACH_TILE, 2), 0.0, 0.0, 0.0);
}

// The widest disc of each tile of a slab level's sources (AlphaPass, before the level's
// gather; an optimisation without a twin: the image is the same): per tile of
// ALPHA_SLAB_REACH_TILE texels a side, the largest radius (texels) of a prepared source that
// spreads anything (alpha_slab_prepare.frag), 0 for an empty tile. alpha_slab_gather.frag
// reaches only as far as the tiles around its texel need.
uniform sampler2D prepared_color;  // k (sum C, sum A)
uniform sampler2D prepared_depth;  // (k sum A z, k sum A t, radius in texels, 0)

layout(location = 0) out vec4 out_reach;

void main() {
    ivec2 size = textureSize(prepared_color, 0);
    ivec2 first = ALPHA_SLAB_REACH_TILE * ivec2(gl_FragCoord.xy);
    ivec2 last = min(first + ALPHA_SLAB_REACH_TILE, size) - 1;
    float widest = 0.0;
    for (int y = first.y; y <= last.y; ++y) {
        for (int x = first.x; x <= last.x; ++x) {
            if (texelFetch(prepared_color, ivec2(x, y), 0).a > 0.0) {
                widest = max(widest, texelFetch(prepared_depth, ivec2(x, y), 0).b);
            }
        }
    }
    out_reach = vec4(widest, 0.0, 0.0, 0.0);
}

// One level of a depth slab's pyramid spread by its CoC discs (AlphaPass; NumPy twin:
// dofsplat.reference.alpha.slab_gather): at each receiving texel i (texel i + origin of the
// level: level 0 is received at the view's pixels, inside the guard band), the sum over the
// texels j within reach of disc_cover(|i - j|, r_j) times j's prepared fields
// (alpha_slab_prepare.frag: already over the lattice area of j's disc, so that each spreads
// exactly its energy and a gathered coverage stays 1 inside a surface). Why the slab's pinhole
// image and not the blurred splats themselves: blurred, a splat's lowered peak makes it a
// veil, and no weight per splat gives the pinhole image's colour where splats overlap in
// order (a mottled floor, a sphere's far side showing through its near one).
#include "disc_gather.glsl"

uniform sampler2D prepared_color;  // k (sum C, sum A)
uniform sampler2D prepared_depth;  // (k sum A z, k sum A t, radius in texels, 0)
uniform sampler2D reach_tiles;     // the widest disc of each tile (alpha_slab_reach.frag)
uniform int origin;
uniform float reach;               // the largest disc radius of the level (texels)

// How far this texel's gather must reach: the widest disc of the tiles within `reach` of it.
float local_reach(ivec2 texel) {
    int k = int(ceil(reach + 0.5)) - 1;
    ivec2 tiles = textureSize(reach_tiles, 0);
    ivec2 low = max((texel - k) / ALPHA_SLAB_REACH_TILE, ivec2(0));
    ivec2 high = min((texel + k) / ALPHA_SLAB_REACH_TILE, tiles - 1);
    float widest = 0.0;
    for (int y = low.y; y <= high.y; ++y) {
        for (int x = low.x; x <= high.x; ++x) {
            widest = max(widest, texelFetch(reach_tiles, ivec2(x, y), 0).r);
        }
    }
    return min(widest, reach);
}

layout(location = 0) out vec4 out_color;  // (sum w C, sum w A)
layout(location = 1) out vec4 out_depth;  // (sum w A z, sum w A t, 0, 0)

void main() {
    ivec2 size = textureSize(prepared_color, 0);
    ivec2 texel = ivec2(gl_FragCoord.xy) + origin;
    float widest = local_reach(texel);
    if (widest <= 0.0) {  // no source near: nothing to gather
        out_color = vec4(0.0);
        out_depth = vec4(0.0);
        return;
    }
    float reach2 = (widest + 0.5) * (widest + 0.5);  // disc_cover > 0 needs dist < r + 1/2
    int k = int(ceil(widest + 0.5)) - 1;
    vec4 color_sums = vec4(0.0);
    vec2 depth_sums = vec2(0.0);
    for (int dy = max(-k, -texel.y); dy <= min(k, size.y - 1 - texel.y); ++dy) {
        int span = int(sqrt(max(reach2 - float(dy * dy), 0.0)));
        for (int dx = max(-span, -texel.x); dx <= min(span, size.x - 1 - texel.x); ++dx) {
            ivec2 other = texel + ivec2(dx, dy);
            vec4 color = texelFetch(prepared_color, other, 0);
            if (color.a <= 0.0) continue;
            vec4 depth = texelFetch(prepared_depth, other, 0);
            float cover = disc_cover(sqrt(float(dx * dx + dy * dy)), depth.b);
            color_sums += cover * color;
            depth_sums += cover * depth.rg;
        }
    }
    out_color = color_sums;
    out_depth = vec4(depth_sums, 0.0, 0.0);
}

// What one level of a depth slab's pyramid spreads (AlphaPass; NumPy twin: dofsplat.reference.
// alpha.slab_prepare): each texel's sums less the share that moves up a level, over the
// lattice area of its disc, and the disc's radius in texels (its CoC radius over 2^level, at
// least POSTFILTER_MIN_RADIUS_PX; 0 where it spreads nothing), so that the gather's inner loop
// is two fetches.
#define SLAB_LEVELS 1
#define LATTICE_AREA_TABLE 1
#include "disc_gather.glsl"

uniform sampler2D level_color;  // (sum C, sum A)
uniform sampler2D level_depth;  // (sum A z, sum A t, 0, 0)
uniform int level;
uniform int top_level;
uniform float coc_per_inverse_depth;
uniform float inverse_focus;

layout(location = 0) out vec4 out_color;  // k (sum C, sum A)
layout(location = 1) out vec4 out_depth;  // (k sum A z, k sum A t, radius, 0)

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 color = texelFetch(level_color, texel, 0);
    vec4 depth = texelFetch(level_depth, texel, 0);
    float radius_px = slab_radius_px(color, depth, coc_per_inverse_depth, inverse_focus);
    float radius = max(radius_px / exp2(float(level)), POSTFILTER_MIN_RADIUS_PX);
    float k = (1.0 - level_up_share(radius_px, level, top_level)) / lattice_area(radius);
    out_color = k * color;
    // Radius 0 where the texel spreads nothing (empty, or moved up whole): the reach tiles
    // (alpha_slab_reach.frag) take the largest radius of what is spread.
    out_depth = vec4(k * depth.rg, out_color.a > 0.0 ? radius : 0.0, 0.0);
}

// The next level of a depth slab's pyramid (AlphaPass; NumPy twin: dofsplat.reference.alpha.
// slab_downsample): each texel the sum of the (up to) four texels of `level` below it, each
// taken by its level_up_share() (the part of it whose disc is too wide for that level).
#define SLAB_LEVELS 1
#include "disc_gather.glsl"

uniform sampler2D level_color;  // level `level`: (sum C, sum A)
uniform sampler2D level_depth;  // (sum A z, sum A t, 0, 0)
uniform int level;
uniform int top_level;
uniform float coc_per_inverse_depth;
uniform float inverse_focus;

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    ivec2 size = textureSize(level_color, 0);
    ivec2 first = 2 * ivec2(gl_FragCoord.xy);
    vec4 color_sums = vec4(0.0);
    vec4 depth_sums = vec4(0.0);
    for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
            ivec2 child = first + ivec2(dx, dy);
            if (child.x >= size.x || child.y >= size.y) continue;  // a partial texel
            vec4 color = texelFetch(level_color, child, 0);
            vec4 depth = texelFetch(level_depth, child, 0);
            float up = level_up_share(
                slab_radius_px(color, depth, coc_per_inverse_depth, inverse_focus),
                level, top_level);
            color_sums += up * color;
            depth_sums += up * depth;
        }
    }
    out_color = color_sums;
    out_depth = depth_sums;
}

// A coarse level of a depth slab's pyramid, gathered, added to the view's sums (AlphaPass,
// blended ONE + ONE; NumPy twin: dofsplat.reference.alpha.slab_upsample): interpolated
// bilinearly between texel centres (clamped at the level's edge; by hand, since a texture
// unit may interpolate with 8-bit weights) and divided by the 4^level pixels a texel holds.
uniform sampler2D level_color;  // (sum w C, sum w A)
uniform sampler2D level_depth;  // (sum w A z, sum w A t, 0, 0)
uniform int level;
uniform int guard_px;           // pixel p of the view is p + guard_px of the banded level 0

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

vec4 bilinear(sampler2D level_texture, ivec2 low, ivec2 high, vec2 f) {
    vec4 bottom = mix(texelFetch(level_texture, low, 0),
                      texelFetch(level_texture, ivec2(high.x, low.y), 0), f.x);
    vec4 top = mix(texelFetch(level_texture, ivec2(low.x, high.y), 0),
                   texelFetch(level_texture, high, 0), f.x);
    return mix(bottom, top, f.y);
}

void main() {
    ivec2 size = textureSize(level_color, 0);
    float scale = exp2(float(level));
    vec2 at = clamp((gl_FragCoord.xy + float(guard_px)) / scale - 0.5, vec2(0.0),
                    vec2(size - 1));
    ivec2 low = min(ivec2(floor(at)), max(size - 2, ivec2(0)));
    ivec2 high = min(low + 1, size - 1);
    vec2 f = at - vec2(low);
    float area = scale * scale;
    out_color = bilinear(level_color, low, high, f) / area;
    out_depth = bilinear(level_depth, low, high, f) / area;
}

// A depth slab's blurred sums (AlphaPass; NumPy twin: dofsplat.reference.alpha): every fragment
// of the slab's CoC-widened splats adds w = alpha * gamma as (w c, w) and (w z, w t, 0, 0), alpha
// as in alpha_composite.frag and gamma the slab's pinhole coverage per unit alpha at the
// splat's centre pixel, (1 - exp(L)) / S of alpha_slab_coverage.frag's sums (S, L). Why gamma:
// blurring keeps each splat's integrated alpha, so the sum of alpha over a blurred surface is
// its pinhole sum of alpha blurred; gamma turns that into its pinhole coverage blurred, which is
// what the lens average shows (the veils' 1 - exp(-sum alpha) falls short inside a surface and
// spreads too far at its blurred edge). t: right behind another slab (after_slab), the share of
// the splat that slab leaves uncovered in the pinhole view at its centre (exp(L) of that
// slab's sums; 1 otherwise): the part of this slab beside the previous one, not behind it,
// which alpha_slab_resolve.frag adds to it instead of compositing it "over" (its seam).
#include "common.glsl"
#include "splat_fragment.glsl"

uniform sampler2D slab_coverage;
uniform sampler2D previous_coverage;
uniform bool after_slab;

layout(location = 0) out vec4 out_color;  // (w c, w)
layout(location = 1) out vec4 out_depth;  // (w z, w t, 0, 0)

void main() {
    float r2 = splat_radius2();
    if (!inside_cutoff(r2)) discard;
    float alpha = min(fs_splat.opacity * fs_splat.amplitude * kernel_profile(r2), ALPHA_MAX);
    ivec2 size = textureSize(slab_coverage, 0);
    ivec2 centre = clamp(ivec2(floor(fs_splat.center_px)), ivec2(0), size - 1);
    vec2 sums = texelFetch(slab_coverage, centre, 0).rg;
    float gamma = sums.r > 0.0 ? (1.0 - exp(sums.g)) / sums.r : 1.0;
    float beside = after_slab ? exp(texelFetch(previous_coverage, centre, 0).g) : 1.0;
    float w = alpha * gamma;
    out_color = vec4(w * fs_splat.color, w);
    out_depth = vec4(w * fs_splat.view_depth, w * beside, 0.0, 0.0);
}

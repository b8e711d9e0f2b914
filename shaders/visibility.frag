// Visibility pass of one layer (NumPy twin: dofsplat.reference.passes.visibility_pass): the bound
// target keeps, per pixel, the nearest far end (depth + range) of the fragments not taken by
// earlier layers (MIN blending into R32F, cleared to 1: no bound). That far end bounds the layer:
// fragments whose near end lies in front of it belong to the same surface. A float32 target, not a
// 24-bit depth buffer: its step of depth_scale / 2^24 (2.4e-4 scene units at far = 1000) would
// swamp small same-surface ranges, where float32 keeps the bound to ~1e-7 of the depth.
// With a single layer (an opaque view without CoC blur) only the splats' discs bound the layer,
// as in classic visibility splatting: the anti-aliasing fringe of a silhouette then blends with
// whatever lies behind it instead of hiding it (no dark rings). With several layers every
// fragment out to LAYER_BOUND_SIGMA beyond the CoC disc bounds its layer, so that a blurred
// fringe becomes a layer of its own, while the kernel's faint tail beyond it does not.
// The second target keeps, per pixel, the farthest near end (depth - range) of the fragments that
// bound the layer, as -near_end (MIN blending into R32F, cleared to EMPTY_DEPTH, which reads as
// a near end of -1, nearer than any bound: none). The peel mask (peel_mask.frag) compares it with
// the bound: the next visibility pass has work only where it lies beyond.
#include "common.glsl"
#include "splat_fragment.glsl"

uniform bool bound_by_discs_only;

layout(location = 0) out float out_bound;
layout(location = 1) out float out_farthest_near_end;

void main() {
    float r2 = splat_radius2();
    if (!(bound_by_discs_only ? inside_disc(r2) : bounds_layer(r2))) discard;
    vec2 depth_range = fragment_depth_interval();
    float depth = depth_range.x;
    float near_end = (depth - depth_range.y) / depth_scale;
    if (taken_by_earlier_layer(near_end)) discard;
    // Clamped below the clear value: a far end past it (a huge range) still bounds the layer.
    out_bound = min((depth + depth_range.y) / depth_scale, LARGEST_BOUND);
    out_farthest_near_end = -near_end;
}

// Accumulation pass (NumPy twin: dofsplat.reference.passes.accumulation_pass, per layer): once
// the visibility passes have bounded a group of up to LAYERS_PER_PASS layers, one draw assigns
// each fragment to the first layer whose bound its near end (depth - range) does not pass, and
// adds (rho c, rho) and (rho depth, rho opacity, rho merge range, rho) to that layer's pair of
// targets with additive blending (zero to the others). One pass per group instead of one per layer: each
// fragment is rasterised and shaded once. The first target may be float16
// (render.accumulation_precision); the second is always float32 and carries its own rho, so that
// mean depths, ranges and opacities never divide by a half-precision sum.
#include "common.glsl"
#include "splat_fragment.glsl"

// The visibility bounds of this group's layers, layer i's in channel i: one layer's own bound,
// or several gathered by layer_bounds.frag (one fetch instead of one per layer).
uniform sampler2D layer_bounds;

layout(location = 0) out vec4 out_layers[2 * LAYERS_PER_PASS];

void main() {
    // A fragment that adds nothing writes zeros rather than being discarded: with a discard this
    // shader ran about 2x as long on llvmpipe (default scene 400x300, 32 px CoC), and blending
    // zeros leaves every sum as it was, bit for bit.
    float r2 = splat_radius2();
    bool adds = inside_cutoff(r2);
#ifdef BOUNDING_FRAGMENTS_ONLY
    adds = adds && bounds_layer(r2);
#endif
    vec2 depth_range = fragment_depth_interval();
    float depth = depth_range.x;
    float near_end = (depth - depth_range.y) / depth_scale;
    adds = adds && !taken_by_earlier_layer(near_end);
    vec4 bounds = texelFetch(layer_bounds, ivec2(gl_FragCoord.xy), 0);
    int layer = -1;  // none: behind the last layer peeled
    for (int i = LAYERS_PER_PASS - 1; i >= 0; --i) {
        if (near_end <= bounds[i]) layer = i;
    }
    if (!adds) layer = -1;
    float rho = fs_splat.amplitude * kernel_profile(r2) * lens_shear_weight();
    vec4 color_weight = vec4(rho * fs_splat.color, rho);
    vec4 depth_opacity_range = vec4(rho * depth, rho * fs_splat.opacity,
                                    rho * fs_splat.merge_range, rho);
    for (int i = 0; i < LAYERS_PER_PASS; ++i) {
        out_layers[2 * i] = i == layer ? color_weight : vec4(0.0);
        out_layers[2 * i + 1] = i == layer ? depth_opacity_range : vec4(0.0);
    }
}

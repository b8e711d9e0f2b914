// Accumulation pass of one layer (NumPy twin: dofsplat.reference.passes.accumulation_pass):
// fragments whose near end (depth - range) passes the layer's visibility bound (depth test LEQUAL,
// no depth writes) add (rho c, rho) and (rho depth, rho opacity, rho range) with additive blending.
#include "common.glsl"
#include "splat_fragment.glsl"

layout(location = 0) out vec4 out_color_weight;
layout(location = 1) out vec4 out_depth_opacity_range;

void main() {
    float r2 = splat_radius2();
    if (!inside_cutoff(r2)) discard;
    float rho = fs_amplitude * exp(-0.5 * r2);
    float depth = fragment_view_depth();
    float near_end = (depth - fs_depth_range) / depth_scale;
    if (taken_by_earlier_layer(near_end)) discard;
    gl_FragDepth = near_end;
    out_color_weight = vec4(rho * fs_color, rho);
    out_depth_opacity_range = vec4(rho * depth, rho * fs_opacity, rho * fs_depth_range, 0.0);
}

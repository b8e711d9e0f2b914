// A depth slab's pinhole coverage sums (AlphaPass; NumPy twin:
// dofsplat.reference.alpha.slab_coverage_weights): the slab's splats drawn unblurred (the view's
// uniforms with no CoC), each fragment's alpha = min(opacity * profile, ALPHA_MAX) added as
// (alpha, log(1 - alpha)), so that per pixel 1 - exp(.g) is the slab's own pinhole coverage
// (the product of (1 - alpha) needs no order) and .r the sum it comes from.
#include "common.glsl"
#include "splat_fragment.glsl"

layout(location = 0) out vec4 out_sums;

void main() {
    float r2 = splat_radius2();
    if (!inside_cutoff(r2)) discard;
    float alpha = min(fs_splat.opacity * fs_splat.amplitude * kernel_profile(r2), ALPHA_MAX);
    out_sums = vec4(alpha, log(1.0 - alpha), 0.0, 0.0);
}

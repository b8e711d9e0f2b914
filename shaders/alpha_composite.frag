// Alpha compositing pass (NumPy twin: dofsplat.reference.alpha.alpha_composite_pass), the
// captures' own model: every fragment inside its splat's cutoff has
// alpha = min(opacity * amplitude * profile, ALPHA_MAX) (splat.vert's alpha setup: 3DGS's
// opacity * exp(-d^T V^-1 d / 2) unblurred, the CoC-blurred kernel with its integral kept under
// blur) and adds premultiplied (alpha c, alpha) and (alpha z, 0, 0, alpha), z the splat's centre
// view depth, with front-to-back "under" blending (AlphaPass: the splats drawn nearest first).
#include "common.glsl"
#include "splat_fragment.glsl"

layout(location = 0) out vec4 out_color;  // (alpha c, alpha)
layout(location = 1) out vec4 out_depth;  // (alpha z, 0, 0, alpha): the postfilter's depth

void main() {
    float r2 = splat_radius2();
    if (!inside_cutoff(r2)) discard;
    float alpha = min(fs_splat.opacity * fs_splat.amplitude * kernel_profile(r2), ALPHA_MAX);
    out_color = vec4(alpha * fs_splat.color, alpha);
    out_depth = vec4(alpha * fs_splat.view_depth, 0.0, 0.0, alpha);
}

// The screen quad of one set-up splat, drawn instanced (4-vertex triangle strip per instance)
// by every visibility, accumulation and alpha pass: its attributes are one row of the setup
// pass's buffer (SetupPass, the outputs of splat.vert), so the per-splat setup runs once per
// view however many passes draw the splat. The quad is the conservative bound (disc + 3 sigmas),
// at depth 0 (window depth 0.5, which the peel mask's depth test compares against); the
// fragments get the splat's SplatFragmentInputs unchanged (splat_fragment.glsl).
#include "common.glsl"

// The SplatFragmentInputs members, one attribute each (in_ + the member's name).
in vec2 in_center_px;
in vec3 in_conic;
in float in_amplitude;
in vec3 in_color;
in float in_opacity;
in float in_view_depth;
in float in_depth_range;
in float in_merge_range;
in vec3 in_eye_position;
in vec3 in_eye_axis_u;
in vec3 in_eye_axis_v;
in float in_disc_radius_sigmas;
in vec2 in_coc_weight_slope;
// Of SplatQuadInputs, the bound.
in vec2 in_half_extent_px;

flat out SplatFragmentInputs fs_splat;

void main() {
    vec2 side = vec2(gl_VertexID & 1, gl_VertexID >> 1) * 2.0 - 1.0;
    vec2 px = in_center_px + side * in_half_extent_px;
    gl_Position = vec4(2.0 * px / viewport_px - 1.0, 0.0, 1.0);
    fs_splat = SplatFragmentInputs(in_center_px, in_conic, in_amplitude, in_color, in_opacity,
                                   in_view_depth, in_depth_range, in_merge_range,
                                   in_eye_position, in_eye_axis_u, in_eye_axis_v,
                                   in_disc_radius_sigmas, in_coc_weight_slope);
}

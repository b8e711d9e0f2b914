// Emits the screen-aligned quad of each visible splat's conservative 3-sigma bound and hands the
// splat's parameters to the fragment stage unchanged.
#include "common.glsl"

layout(points) in;
layout(triangle_strip, max_vertices = 4) out;

in vec2 vs_center_px[];
in vec3 vs_conic[];
in float vs_amplitude[];
in vec2 vs_half_extent_px[];
in vec3 vs_color[];
in float vs_opacity[];
in float vs_view_depth[];
in float vs_depth_range[];
in float vs_merge_range[];
in vec3 vs_eye_position[];
in vec3 vs_eye_axis_u[];
in vec3 vs_eye_axis_v[];
in float vs_disc_radius_sigmas[];
in vec2 vs_coc_weight_slope[];
in float vs_visible[];

flat out vec2 fs_center_px;
flat out vec3 fs_conic;
flat out float fs_amplitude;
flat out vec3 fs_color;
flat out float fs_opacity;
flat out float fs_view_depth;
flat out float fs_depth_range;
flat out float fs_merge_range;
flat out vec3 fs_eye_position;
flat out vec3 fs_eye_axis_u;
flat out vec3 fs_eye_axis_v;
flat out float fs_disc_radius_sigmas;
flat out vec2 fs_coc_weight_slope;

void main() {
    if (vs_visible[0] < 0.5) return;
    for (int corner = 0; corner < 4; ++corner) {
        vec2 side = vec2(corner & 1, corner >> 1) * 2.0 - 1.0;
        vec2 px = vs_center_px[0] + side * vs_half_extent_px[0];
        gl_Position = vec4(2.0 * px / viewport_px - 1.0, 0.0, 1.0);
        fs_center_px = vs_center_px[0];
        fs_conic = vs_conic[0];
        fs_amplitude = vs_amplitude[0];
        fs_color = vs_color[0];
        fs_opacity = vs_opacity[0];
        fs_view_depth = vs_view_depth[0];
        fs_depth_range = vs_depth_range[0];
        fs_merge_range = vs_merge_range[0];
        fs_eye_position = vs_eye_position[0];
        fs_eye_axis_u = vs_eye_axis_u[0];
        fs_eye_axis_v = vs_eye_axis_v[0];
        fs_disc_radius_sigmas = vs_disc_radius_sigmas[0];
        fs_coc_weight_slope = vs_coc_weight_slope[0];
        EmitVertex();
    }
    EndPrimitive();
}

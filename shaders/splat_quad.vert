// The screen quad of one set-up splat, drawn instanced (4-vertex triangle strip per instance)
// by every visibility, accumulation and alpha pass: its attributes are one row of the setup
// pass's buffer (SetupPass, the outputs of splat.vert), so the per-splat setup runs once per
// view however many passes draw the splat. The quad is the conservative bound (disc + 3 sigmas),
// at window depth MASK_VISIBILITY_QUAD_DEPTH, which the peel mask's depth test compares
// (dofsplat.constants MASK_*); the fragments get the splat's SplatFragmentInputs unchanged
// (splat_fragment.glsl).
#include "common.glsl"

// Whether the pass tests its quads against the peel mask (depth test LESS: passes where the
// quad's depth lies below the mask's); if so, a quad over none of whose mask tiles
// (peel_tiles.frag: the greatest mask value per tile) lies above it is moved out of the view,
// not rasterised.
uniform bool mask_test;
uniform sampler2D mask_tiles;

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

// Whether some pixel of the window rectangle lo_px .. hi_px may pass the pass's mask test.
bool may_pass_mask(vec2 lo_px, vec2 hi_px) {
    if (!mask_test) return true;
    ivec2 last = textureSize(mask_tiles, 0) - 1;
    ivec2 lo = clamp(ivec2(floor(lo_px / float(MASK_TILE_PX))), ivec2(0), last);
    ivec2 hi = clamp(ivec2(floor(hi_px / float(MASK_TILE_PX))), ivec2(0), last);
    if (any(greaterThanEqual(hi - lo, ivec2(MASK_TILES_PER_QUAD)))) return true;
    for (int y = lo.y; y <= hi.y; ++y) {
        for (int x = lo.x; x <= hi.x; ++x) {
            if (MASK_VISIBILITY_QUAD_DEPTH < texelFetch(mask_tiles, ivec2(x, y), 0).r) return true;
        }
    }
    return false;
}

void main() {
    if (!may_pass_mask(in_center_px - in_half_extent_px, in_center_px + in_half_extent_px)) {
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);  // outside the clip volume: nothing drawn
        return;
    }
    vec2 side = vec2(gl_VertexID & 1, gl_VertexID >> 1) * 2.0 - 1.0;
    vec2 px = in_center_px + side * in_half_extent_px;
    gl_Position = vec4(2.0 * px / viewport_px - 1.0, 2.0 * MASK_VISIBILITY_QUAD_DEPTH - 1.0, 1.0);
    fs_splat = SplatFragmentInputs(in_center_px, in_conic, in_amplitude, in_color, in_opacity,
                                   in_view_depth, in_depth_range, in_merge_range,
                                   in_eye_position, in_eye_axis_u, in_eye_axis_v,
                                   in_disc_radius_sigmas, in_coc_weight_slope);
}

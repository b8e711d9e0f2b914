// The vertex stage of every visibility, accumulation and alpha pass: one point per set-up
// splat, whose attributes are one row of the setup pass's buffer (SetupPass, the outputs of
// splat.vert), so the per-splat setup runs once per view however many passes draw the splat.
// It decides whether the splat's quad can touch an open pixel of the peel mask and hands the
// splat on to splat_quad.geom, which emits the quad. A point and a geometry shader, not an
// instanced 4-vertex strip: on llvmpipe the instanced quads made a 1M-surfel pinhole frame 8 %
// slower than the per-pass setup before them, the points 3 % (512x512; 400x300 default scene:
// pinhole 0.98x / 1.03x, blurred 1.02x / 1.05x the per-pass setup's speed; one interleaved
// run of the three, docs/design-notes.md).
#include "common.glsl"
#ifdef LENS_VISIBILITY
// The accumulation passes of a blurred opaque view weight each splat's kernel by it.
#include "lens_visibility.glsl"
#endif

// Whether the pass tests its quads against the peel mask (depth test LESS: passes where the
// quad's depth lies below the mask's); if so, a quad over none of whose mask tiles
// (peel_tiles.frag: the greatest mask value per tile) lies above it is not emitted.
uniform bool mask_test;
uniform sampler2D mask_tiles;
// How far beyond its CoC disc, in kernel sigmas, the pass's fragments can count (SetupPass.
// draw_quads): the setup's bound (KERNEL_CUTOFF_SIGMA) shrunk to it, so that a pass that keeps
// fewer fragments rasterises fewer (the visibility passes: LAYER_BOUND_SIGMA, or the disc).
uniform float quad_reach_sigmas;

// The SplatFragmentInputs members, one attribute each (in_ + the member's name).
in vec2 in_center_px;
in vec3 in_conic;
in float in_amplitude;
in vec3 in_color;
in float in_opacity;
in float in_view_depth;
in float in_depth_range;
in float in_fringe_depth_range;
in float in_merge_range;
in vec3 in_eye_position;
in vec3 in_eye_axis_u;
in vec3 in_eye_axis_v;
in float in_disc_radius_sigmas;
in vec2 in_coc_weight_slope;
// Of SplatQuadInputs, the bound.
in vec2 in_half_extent_px;

out SplatFragmentInputs vs_splat;
out SplatPlaneInputs vs_plane;
out vec2 vs_half_extent_px;
out float vs_drawn;  // 1: the quad may touch an open pixel of the mask (always without a mask)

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

// The splat's tangent plane as fragment_depth_interval() reads it (SplatPlaneInputs).
SplatPlaneInputs splat_plane(vec3 p, vec3 u, vec3 v) {
    vec3 n = cross(u, v);
    vec3 u_dual = u / dot(u, u);
    vec3 v_dual = v / dot(v, v);
    return SplatPlaneInputs(transpose(mat3(n, u_dual, v_dual)) * pixel_to_ray(),
                            vec3(dot(n, p), dot(p, u_dual), dot(p, v_dual)),
                            vec4(p.z, u.z, v.z, 1e-12 * dot(n, n)));
}

// The quad's half extent for this pass. The setup's bound is (b + KERNEL_CUTOFF_SIGMA)
// sqrt(diag V) (splat.vert), b the disc radius in sigmas, unless capped at MAX_BOUND_VIEWPORTS
// viewports; an axis so capped keeps the bound as it is (a larger quad, never a smaller one).
vec2 pass_half_extent_px() {
    if (quad_reach_sigmas >= KERNEL_CUTOFF_SIGMA
        || any(greaterThanEqual(in_half_extent_px, MAX_BOUND_VIEWPORTS * viewport_px))) {
        return in_half_extent_px;
    }
    float b = in_disc_radius_sigmas;
    // A hair over the ratio, so that rounding cannot drop a fragment on the reach's ellipse.
    float shrink = (b + quad_reach_sigmas) / (b + KERNEL_CUTOFF_SIGMA) * 1.0001;
    return in_half_extent_px * shrink + 0.01;
}

void main() {
    vs_plane = splat_plane(in_eye_position, in_eye_axis_u, in_eye_axis_v);
    vec2 half_extent = pass_half_extent_px();
    vs_drawn = may_pass_mask(in_center_px - half_extent, in_center_px + half_extent) ? 1.0 : 0.0;
    vs_half_extent_px = half_extent;
    float amplitude = in_amplitude;
#ifdef LENS_VISIBILITY
    amplitude *= lens_visibility(in_center_px, in_view_depth);
#endif
    vs_splat = SplatFragmentInputs(in_center_px, in_conic, amplitude, in_color, in_opacity,
                                   in_view_depth, in_depth_range, in_fringe_depth_range,
                                   in_merge_range,
                                   in_eye_position, in_eye_axis_u, in_eye_axis_v,
                                   in_disc_radius_sigmas, in_coc_weight_slope);
}

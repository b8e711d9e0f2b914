// The lens-visibility weight of a blurred view's splat (NumPy twin:
// dofsplat.reference.lens_visibility.lens_visibility_pass, which says why): where the pinhole
// view hides it just behind the surface in front (in that surface's layer), the light the lens
// lets past that surface; hidden deeper, behind a surface on its side of the focus that is
// blurred less, that light as a share of what the layers' "over" lets past it; 1 elsewhere.
// The pinhole front layer: the first layer's sums of the view without its blur, of its
// bounding fragments, from a LOD cut of its own (dofsplat.pipeline.pinhole_front_view;
// LensVisibilityPass.pinhole_front_layer).

uniform sampler2D front_color_weight;          // (sum rho c, sum rho): .a the coverage
// (sum rho z, sum rho opacity, sum rho merge range, sum rho)
uniform sampler2D front_depth_opacity_range;
uniform float coc_per_inverse_depth;
uniform float inverse_focus;
uniform float near_depth;
#ifndef MERGED_RANGES
#define MERGED_RANGES 4.0
#endif

// Where nothing is: farther than any depth (the twin's inf).
const float NO_FRONT_DEPTH = 3.0e38;

// The texel of a window position, the nearest edge texel beyond the image. Clamped as floats:
// a huge CoC's taps lie beyond int range, whose conversion GLSL leaves undefined.
ivec2 front_texel(vec2 px) {
    vec2 last = vec2(textureSize(front_color_weight, 0) - 1);
    return ivec2(clamp(floor(px), vec2(0.0), last));
}

float signed_coc_px(float z) {
    return coc_per_inverse_depth * (1.0 / z - inverse_focus);
}

// Tap k of the Fibonacci spiral over the unit disc (the twin's disc_taps()).
vec2 disc_tap(int k) {
    float t = float(k) + 0.5;
    float angle = t * GOLDEN_ANGLE;
    return sqrt(t / float(LENS_VISIBILITY_TAPS)) * vec2(cos(angle), sin(angle));
}

// The share of the light the front stops where it lies nearer than ``limit``, at a window
// position: its coverage times its opacity.
float stopped_by_front(vec2 px, float limit) {
    ivec2 texel = front_texel(px);
    vec4 sums = texelFetch(front_depth_opacity_range, texel, 0);
    if (!(sums.w > 0.0 && sums.x / sums.w < limit)) return 0.0;
    return clamp(texelFetch(front_color_weight, texel, 0).a, 0.0, 1.0) * sums.y / sums.w;
}

// Of LENS_VISIBILITY_TAPS lens points t, the sum of 1 - stopped_by_front(centre + radius t).
float seen_by_taps(vec2 center_px, float radius, float limit) {
    float seen = 0.0;
    for (int k = 0; k < LENS_VISIBILITY_TAPS; ++k) {
        seen += 1.0 - stopped_by_front(center_px + radius * disc_tap(k), limit);
    }
    return seen;
}

float lens_visibility(vec2 center_px, float z) {
    float rho_splat = signed_coc_px(max(z, near_depth));
    float taps = float(LENS_VISIBILITY_TAPS);
    vec4 centre = texelFetch(front_depth_opacity_range, front_texel(center_px), 0);
    float front = centre.w > 0.0 ? centre.x / centre.w : NO_FRONT_DEPTH;
    float front_range = centre.w > 0.0 ? centre.z / centre.w : 0.0;
    float rho_front = signed_coc_px(centre.w > 0.0 ? front : 1.0);
    if (sign(rho_front) != sign(rho_splat)) return 1.0;
    // Hidden just behind the front, within the reach of its own CoC: the layers take it into
    // the front's layer, where no "over" hides it; the light the lens lets past in full.
    float gap = z - front;
    float same_layer_reach = front_range + SAME_LAYER_COC_EXTENTS * abs(rho_splat) * z / eta;
    if (gap > front_range && gap < same_layer_reach) {
        return seen_by_taps(center_px, rho_splat - rho_front, z - front_range) / taps;
    }
    // Hidden behind a nearer surface that is blurred less: the layers composite its light
    // under that surface's fringe.
    float limit = z * (1.0 - HIDDEN_DEPTH_FRACTION);
    if (!(front < limit) || abs(rho_splat) <= abs(rho_front)) return 1.0;
    // Lens point t (unit disc) carries the splat's light to the pixel centre + rho_splat t,
    // past the nearer surface's depth at centre + (rho_splat - rho_front) t.
    float seen = seen_by_taps(center_px, rho_splat - rho_front, limit);
    float under_over = seen_by_taps(center_px, rho_splat, limit);
    float past_over = under_over > 0.0 ? min(seen / under_over, 1.0) : 1.0;
    float share = min(abs(rho_splat - rho_front) / LENS_VISIBILITY_RAMP_PX, 1.0);
    float seen_by_lens = 1.0 - share * (1.0 - seen / taps);
    float blurred = min(abs(rho_front) / (LENS_VISIBILITY_BLURRED_RATIO * abs(rho_splat)), 1.0);
    return mix(past_over, seen_by_lens, blurred);
}

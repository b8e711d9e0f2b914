// The lens-visibility weight of a blurred view's splat (NumPy twin:
// dofsplat.reference.lens_visibility.lens_visibility_pass, which says why): where the pinhole
// view hides it behind a surface on its side of the focus that is blurred less, how much of its
// light the lens lets past that surface, as a share of what the layers' "over" lets past it;
// 1 elsewhere. The pinhole front layer: the first layer's sums of the view without its blur,
// from a LOD cut of its own (dofsplat.pipeline.pinhole_front_view;
// LensVisibilityPass.pinhole_front_layer).

uniform sampler2D front_color_weight;          // (sum rho c, sum rho): .a the coverage
uniform sampler2D front_depth_opacity_range;   // (sum rho z, ., ., sum rho): the mean depth
uniform float coc_per_inverse_depth;
uniform float inverse_focus;
uniform float near_depth;

// Where nothing is: farther than any depth (the twin's inf).
const float NO_FRONT_DEPTH = 3.0e38;

// The texel of a window position, the nearest edge texel beyond the image. Clamped as floats:
// a huge CoC's taps lie beyond int range, whose conversion GLSL leaves undefined.
ivec2 front_texel(vec2 px) {
    vec2 last = vec2(textureSize(front_color_weight, 0) - 1);
    return ivec2(clamp(floor(px), vec2(0.0), last));
}

float front_depth(ivec2 texel) {
    vec4 sums = texelFetch(front_depth_opacity_range, texel, 0);
    return sums.w > 0.0 ? sums.x / sums.w : NO_FRONT_DEPTH;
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

// The front's coverage of what lies nearer than ``limit`` at a window position.
float nearer_coverage(vec2 px, float limit) {
    ivec2 texel = front_texel(px);
    if (!(front_depth(texel) < limit)) return 0.0;
    return clamp(texelFetch(front_color_weight, texel, 0).a, 0.0, 1.0);
}

float lens_visibility(vec2 center_px, float z) {
    float limit = z * (1.0 - HIDDEN_DEPTH_FRACTION);
    float front = front_depth(front_texel(center_px));
    if (!(front < limit)) return 1.0;
    float rho_splat = signed_coc_px(max(z, near_depth));
    float rho_front = signed_coc_px(front);
    if (sign(rho_front) != sign(rho_splat) || abs(rho_splat) <= abs(rho_front)) return 1.0;
    // Lens point t (unit disc) carries the splat's light to the pixel centre + rho_splat t,
    // past the nearer surface's depth at centre + (rho_splat - rho_front) t.
    float seen = 0.0, under_over = 0.0;
    for (int k = 0; k < LENS_VISIBILITY_TAPS; ++k) {
        vec2 t = disc_tap(k);
        seen += 1.0 - nearer_coverage(center_px + (rho_splat - rho_front) * t, limit);
        under_over += 1.0 - nearer_coverage(center_px + rho_splat * t, limit);
    }
    float taps = float(LENS_VISIBILITY_TAPS);
    float past_over = under_over > 0.0 ? min(seen / under_over, 1.0) : 1.0;
    float share = min(abs(rho_splat - rho_front) / LENS_VISIBILITY_RAMP_PX, 1.0);
    float seen_by_lens = 1.0 - share * (1.0 - seen / taps);
    float blurred = min(abs(rho_front) / (LENS_VISIBILITY_BLURRED_RATIO * abs(rho_splat)), 1.0);
    return mix(past_over, seen_by_lens, blurred);
}

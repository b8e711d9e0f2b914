// The lens-visibility weight of a blurred view's splat (NumPy twin:
// dofsplat.reference.lens_visibility.lens_visibility_pass, which says why): 1 - the mean
// pinhole coverage of what lies nearer than it, over a disc of radius |rho_front - rho_splat|
// around its centre, where the pinhole view hides it behind a surface on its side of the
// focus that is blurred less (its share of that growing over LENS_VISIBILITY_RAMP_PX of
// radius); 1 elsewhere. The pinhole front layer: the first layer's sums of the view without
// its blur, from a LOD cut of its own (dofsplat.pipeline.pinhole_front_view;
// LensVisibilityPass.pinhole_front_layer).

uniform sampler2D front_color_weight;          // (sum rho c, sum rho): .a the coverage
uniform sampler2D front_depth_opacity_range;   // (sum rho z, ., ., sum rho): the mean depth
uniform float coc_per_inverse_depth;
uniform float inverse_focus;
uniform float near_depth;

// Where nothing is: farther than any depth (the twin's inf).
const float NO_FRONT_DEPTH = 3.0e38;

ivec2 front_texel(vec2 px) {
    return clamp(ivec2(floor(px)), ivec2(0), textureSize(front_color_weight, 0) - 1);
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

float lens_visibility(vec2 center_px, float z) {
    float limit = z * (1.0 - HIDDEN_DEPTH_FRACTION);
    float front = front_depth(front_texel(center_px));
    if (!(front < limit)) return 1.0;
    float rho_splat = signed_coc_px(max(z, near_depth));
    float rho_front = signed_coc_px(front);
    if (sign(rho_front) != sign(rho_splat) || abs(rho_splat) <= abs(rho_front)) return 1.0;
    float radius = abs(rho_front - rho_splat);
    float blocked = 0.0;
    for (int k = 0; k < LENS_VISIBILITY_TAPS; ++k) {
        ivec2 texel = front_texel(center_px + radius * disc_tap(k));
        if (front_depth(texel) < limit) {
            blocked += clamp(texelFetch(front_color_weight, texel, 0).a, 0.0, 1.0);
        }
    }
    float share = min(radius / LENS_VISIBILITY_RAMP_PX, 1.0);
    return 1.0 - share * blocked / float(LENS_VISIBILITY_TAPS);
}

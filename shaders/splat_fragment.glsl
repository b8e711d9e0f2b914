// The per-fragment half of a splat, shared by the visibility and accumulation passes.
flat in SplatFragmentInputs fs_splat;  // the splat's setup outputs, from splat_quad.vert
flat in SplatPlaneInputs fs_plane;     // its tangent plane, set up by splat_quad.vert

uniform float depth_scale;  // view depth / depth_scale is what the layer bounds hold
// The disc kernel's profile (dofsplat.disc_profile.disc_profile_table): texel (i, j) holds
// profile(a = i * step, b = j * step), sampled bilinearly (LINEAR, CLAMP_TO_EDGE).
uniform sampler2D disc_profile_table;
#ifdef PEEL
uniform sampler2D previous_layer_depth;  // what earlier layers took (their visibility bound)
#endif

// Mahalanobis radius^2 of this fragment in its splat's screen Gaussian.
float splat_radius2() {
    return mahalanobis2(gl_FragCoord.xy - fs_splat.center_px, fs_splat.conic);
}

// The kernel is cut KERNEL_CUTOFF_SIGMA sigmas beyond its CoC disc (the Gaussian's 3 sigmas).
bool inside_cutoff(float r2) {
    float reach = fs_splat.disc_radius_sigmas + KERNEL_CUTOFF_SIGMA;
    return r2 <= reach * reach;
}

// Within LAYER_BOUND_SIGMA sigmas beyond the CoC disc: the fragments that bound a layer.
bool bounds_layer(float r2) {
    float reach = fs_splat.disc_radius_sigmas + LAYER_BOUND_SIGMA;
    return r2 <= reach * reach;
}

// Inside the splat's disc as it appears on screen (its radius, SIGMA_PER_RADIUS^-1 sigmas, out
// to the CoC disc's edge): the surface proper, as opposed to the fringe the prefilter adds.
bool inside_disc(float r2) {
    float reach = fs_splat.disc_radius_sigmas + 1.0 / SIGMA_PER_RADIUS;
    return r2 <= reach * reach;
}

// Phi(x) by Abramowitz and Stegun 7.1.26 (|error| < 1.5e-7; dofsplat.disc_profile.normal_cdf).
float normal_cdf(float x) {
    float z = abs(x) * 0.7071067811865476;
    float t = 1.0 / (1.0 + 0.3275911 * z);
    float poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027
                                                                         + t * 1.061405429))));
    return 0.5 + 0.5 * sign(x) * (1.0 - poly * exp(-z * z));
}

// The lens-shear weight of this fragment (splat.vert's coc_weight_slope()).
float lens_shear_weight() {
    return max(1.0 + dot(gl_FragCoord.xy - fs_splat.center_px, fs_splat.coc_weight_slope), 0.0);
}

// The kernel's value per unit amplitude at Mahalanobis radius^2 r2 (twin:
// dofsplat.disc_profile.disc_profile): the Gaussian without a disc, the table up to
// DISC_PROFILE_MAX_SIGMAS, beyond it the normal approximation of the Rice distribution.
float kernel_profile(float r2) {
    float b = fs_splat.disc_radius_sigmas;
    if (b <= 0.0) return exp(-0.5 * r2);
    if (b > DISC_PROFILE_MAX_SIGMAS) {
        return 2.0 * KERNEL_TRUNCATED_MASS / (b * b) * normal_cdf(b - sqrt(r2 + 1.0));
    }
    vec2 texel = vec2(sqrt(r2), b) / DISC_PROFILE_STEP + 0.5;
    return texture(disc_profile_table, texel / vec2(textureSize(disc_profile_table, 0))).r;
}

// View depth of the surface under this fragment and its same-surface range, as (depth, range).
// Inside the reconstruction disc: the tangent plane's depth along the pixel ray, the splat's
// tangent-plane range. Outside it (the prefilter and DOF fringe) the plane extrapolated at a
// grazing angle could land in front of a nearer object, while the disc's rim point towards the
// ray's hit is a point of the splat: the interval spans the two depths (the plane's at most
// fringe_depth_range from the rim's), widened by that range. Where the ray misses the plane
// (parallel, or behind the eye): the centre depth with the widest range.
vec2 fragment_depth_interval() {
    float widest = fs_splat.depth_range + fs_splat.fringe_depth_range;
    vec3 ray_dots = fs_plane.ray_dots * vec3(gl_FragCoord.xy, 1.0);  // n, u, v duals . ray
    float denom = ray_dots.x;
    if (abs(denom) < fs_plane.rim.w) return vec2(fs_splat.view_depth, widest);
    float t = fs_plane.plane.x / denom;
    if (t <= 0.0) return vec2(fs_splat.view_depth, widest);
    vec2 uv = t * ray_dots.yz - fs_plane.plane.yz;  // the hit t ray - p in the axes' units
    float rim = 1.0 / SIGMA_PER_RADIUS;
    float r = length(uv);
    if (r <= rim) return vec2(t, fs_splat.depth_range);
    vec2 on_rim = uv * (rim / r);
    float rim_depth = -(fs_plane.rim.x + on_rim.x * fs_plane.rim.y + on_rim.y * fs_plane.rim.z);
    float span = clamp(t - rim_depth, -fs_splat.fringe_depth_range, fs_splat.fringe_depth_range);
    return vec2(rim_depth + 0.5 * span, fs_splat.depth_range + 0.5 * abs(span));
}

// True where an earlier layer already took this fragment (its near end is inside that layer).
bool taken_by_earlier_layer(float near_end_depth) {
#ifdef PEEL
    return near_end_depth <= texelFetch(previous_layer_depth, ivec2(gl_FragCoord.xy), 0).r;
#else
    return false;
#endif
}

// The per-fragment half of a splat, shared by the visibility and accumulation passes.
flat in vec2 fs_center_px;
flat in vec3 fs_conic;
flat in float fs_amplitude;
flat in vec3 fs_color;
flat in float fs_opacity;
flat in float fs_view_depth;
flat in float fs_depth_range;
flat in vec3 fs_eye_position;
flat in vec3 fs_eye_axis_u;
flat in vec3 fs_eye_axis_v;

uniform float depth_scale;  // view depth / depth_scale is what the layer bounds hold
#ifdef PEEL
uniform sampler2D previous_layer_depth;  // what earlier layers took (their visibility bound)
#endif

// Mahalanobis radius^2 of this fragment in its splat's screen Gaussian.
float splat_radius2() {
    return mahalanobis2(gl_FragCoord.xy - fs_center_px, fs_conic);
}

bool inside_cutoff(float r2) {
    return r2 <= KERNEL_CUTOFF_SIGMA * KERNEL_CUTOFF_SIGMA;
}

// Inside the splat's disc as it appears on screen (its radius, SIGMA_PER_RADIUS^-1 sigmas):
// the surface proper, as opposed to the fringe that the prefilter and the CoC blur add.
bool inside_disc(float r2) {
    return r2 <= 1.0 / (SIGMA_PER_RADIUS * SIGMA_PER_RADIUS);
}

// View depth of the surface under this fragment: the tangent plane's depth along the pixel ray
// inside the reconstruction disc, the splat-centre depth outside it (the prefilter and DOF
// fringe), where the plane extrapolated at a grazing angle could land in front of a nearer object.
float fragment_view_depth() {
    vec3 ray = pixel_ray(gl_FragCoord.xy);
    vec3 normal = cross(fs_eye_axis_u, fs_eye_axis_v);
    float denom = dot(normal, ray);
    if (abs(denom) < 1e-12 * dot(normal, normal)) return fs_view_depth;
    float t = dot(normal, fs_eye_position) / denom;
    vec3 q = t * ray - fs_eye_position;
    float u = dot(q, fs_eye_axis_u) / dot(fs_eye_axis_u, fs_eye_axis_u);
    float v = dot(q, fs_eye_axis_v) / dot(fs_eye_axis_v, fs_eye_axis_v);
    bool inside = t > 0.0 && u * u + v * v <= 1.0 / (SIGMA_PER_RADIUS * SIGMA_PER_RADIUS);
    return inside ? t : fs_view_depth;
}

// True where an earlier layer already took this fragment (its near end is inside that layer).
bool taken_by_earlier_layer(float near_end_depth) {
#ifdef PEEL
    return near_end_depth <= texelFetch(previous_layer_depth, ivec2(gl_FragCoord.xy), 0).r;
#else
    return false;
#endif
}

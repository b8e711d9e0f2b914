// Code shared by every splat stage. Numeric constants (KERNEL_CUTOFF_SIGMA, ...) are not written
// here: the loader prepends them as #defines from dofsplat/constants.py.
#include "screen_splat.glsl"

// Not a setup output (those are screen_splat.glsl's): what splat_quad.vert derives, once a
// pass, from a row's tangent plane (its eye-space centre p and axes u, v) for the fragments'
// fragment_depth_interval() (splat_fragment.glsl), which then finds its ray's hit with three
// dot products affine in the pixel instead of rebuilding the plane.
struct SplatPlaneInputs {
    mat3 ray_dots;  // ray_dots * (px, 1) = (n, u / |u|^2, v / |v|^2) . the ray (n = u x v)
    vec3 plane;     // (n . p, p . u / |u|^2, p . v / |v|^2)
    vec4 rim;       // (p.z, u.z, v.z, 1e-12 |n|^2: below it |n . ray| counts as parallel)
};

// --- Frame (one pinhole view; a lens sample of method "accum" is also one of these) --------
uniform mat4 view_from_local;  // local (world minus anchor) -> eye space of this view
uniform vec2 viewport_px;      // (W, H)
uniform float eta;             // focal length in pixels
uniform vec2 lens_shift;       // lens offset / focus distance: the frustum shear of a lens sample

// Screen position (GL window coordinates, y up) of an eye-space point.
vec2 project_px(vec3 eye) {
    float z = -eye.z;
    return 0.5 * viewport_px + eta * (eye.xy / z + lens_shift);
}

// The eye-space ray through window position px is pixel_to_ray() * (px, 1), scaled so that its
// z is -1 (the ray parameter then equals view depth): ((px - viewport / 2) / eta - lens_shift, -1).
mat3 pixel_to_ray() {
    return mat3(vec3(1.0 / eta, 0.0, 0.0), vec3(0.0, 1.0 / eta, 0.0),
                vec3(-0.5 * viewport_px / eta - lens_shift, -1.0));
}

// Mahalanobis radius^2 of an offset under the inverse covariance ("conic") (a, b, c).
float mahalanobis2(vec2 d, vec3 conic) {
    return d.x * d.x * conic.x + 2.0 * d.x * d.y * conic.y + d.y * d.y * conic.z;
}

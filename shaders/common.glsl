// Code shared by every splat stage. Numeric constants (KERNEL_CUTOFF_SIGMA, ...) are not written
// here: the loader prepends them as #defines from dofsplat/constants.py.
#include "screen_splat.glsl"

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

// Eye-space direction of the ray through a window position, scaled so that its z is -1:
// the ray parameter then equals view depth.
vec3 pixel_ray(vec2 px) {
    return vec3((px - 0.5 * viewport_px) / eta - lens_shift, -1.0);
}

// Mahalanobis radius^2 of an offset under the inverse covariance ("conic") (a, b, c).
float mahalanobis2(vec2 d, vec3 conic) {
    return d.x * d.x * conic.x + 2.0 * d.x * d.y * conic.y + d.y * d.y * conic.z;
}

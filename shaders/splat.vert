// Splat setup (NumPy twin: dofsplat.reference.setup.splat_setup). Per surfel: cull, shade,
// project, build the CoC-blurred screen kernel (its conic, amplitude and disc radius in kernel
// sigmas, see kernel_shape()), a conservative screen bound, and the same-surface depth range.
// With alpha_compositing (a capture's Gaussians): no back-face culling or shading, the colour
// from the splat's SH coefficients, no lens-shear weight, and the amplitude of alpha_amplitude().
#include "common.glsl"

in vec3 in_position;  // local coordinates (world minus anchor), so far-away scenes keep precision
in vec3 in_axis_u;    // tangent axes scaled by the reconstruction sigmas: V^r = [u v][u v]^T
in vec3 in_axis_v;
in vec3 in_axis_w;    // a capture's third axis (0 for a surfel): covariance [u v w][u v w]^T
in vec3 in_color;     // linear RGB
in float in_opacity;
in float in_area;     // area weight A_k
in float in_lod_variance;  // isotropic LOD blur of a coarse node (scene units^2; 0 at level 0)
in float in_deviation;     // plane deviation: how far its neighbours lie off its tangent plane

uniform vec3 eye_local;          // this view's eye position in local coordinates
uniform float near_depth;
uniform float far_depth;
uniform float coc_per_inverse_depth;  // eta * aperture radius: R(z) = this * |1/z - 1/P|
uniform float inverse_focus;
uniform float kappa;
uniform bool disc_kernel;  // render.kernel: the lens's disc (true) or a Gaussian of its variance
uniform float prefilter_variance;
uniform float depth_range_scale;  // the user's scale of the same-surface range (epsilon)
uniform bool two_sided;
uniform bool alpha_compositing;  // render.compositing "alpha"

// A capture's SH coefficients (dofsplat.splats.SplatSet.sh): record i's coefficient k is texel
// i * sh_count + k of this RGB32F table, row-major, SH_TABLE_WIDTH texels a row; sh_count = 0:
// no table, the record's colour. Indexed by gl_VertexID: the record (the draw list's index, or
// the transform feedback's vertex), as the one-buffer draw of captures has it.
uniform int sh_count;
uniform sampler2D sh_table;

// Per-surfel Phong (shading 1) or the surfel colour as is (shading 0).
uniform int shading;
uniform float ambient;
uniform float specular;
uniform float shininess;
uniform int light_count;
uniform vec4 light_vector[MAX_LIGHTS];  // w = 1: position (local), w = 0: direction of travel
uniform vec3 light_color[MAX_LIGHTS];   // colour times intensity

// The per-splat outputs (screen_splat.glsl); transform feedback captures both for the read-back.
out SplatFragmentInputs vs_splat;
out SplatQuadInputs vs_quad;

vec3 shade(vec3 n, vec3 to_eye) {
    if (shading == 0) return in_color;
    vec3 c = ambient * in_color;
    for (int i = 0; i < light_count; ++i) {
        vec3 to_light = light_vector[i].w > 0.5
            ? normalize(light_vector[i].xyz - in_position) : -normalize(light_vector[i].xyz);
        float lambert = max(dot(n, to_light), 0.0);
        vec3 h = normalize(to_light + to_eye);
        float spec = lambert > 0.0 ? pow(max(dot(n, h), 0.0), shininess) : 0.0;
        c += light_color[i] * (lambert * in_color + specular * spec);
    }
    return c;
}

vec3 sh_coefficient(int k) {
    int i = gl_VertexID * sh_count + k;
    return texelFetch(sh_table, ivec2(i % SH_TABLE_WIDTH, i / SH_TABLE_WIDTH), 0).rgb;
}

// The linear colour of a capture's splat seen along d (unit, eye to splat): the 3DGS display
// colour max(0.5 + sum_k sh_k Y_k(d), 0) (dofsplat.captures.sh, its basis and signs), then the
// sRGB decode (dofsplat.colour.srgb_to_linear). Twin: dofsplat.reference.setup.capture_color.
vec3 capture_color(vec3 d) {
    vec3 c = SH_C0 * sh_coefficient(0);
    if (sh_count >= 4) {
        c += -SH_C1 * d.y * sh_coefficient(1) + SH_C1 * d.z * sh_coefficient(2)
           - SH_C1 * d.x * sh_coefficient(3);
    }
    if (sh_count >= 9) {
        float xx = d.x * d.x, yy = d.y * d.y, zz = d.z * d.z;
        c += SH_C2_0 * d.x * d.y * sh_coefficient(4) + SH_C2_1 * d.y * d.z * sh_coefficient(5)
           + SH_C2_2 * (2.0 * zz - xx - yy) * sh_coefficient(6)
           + SH_C2_3 * d.x * d.z * sh_coefficient(7) + SH_C2_4 * (xx - yy) * sh_coefficient(8);
        if (sh_count >= 16) {
            c += SH_C3_0 * d.y * (3.0 * xx - yy) * sh_coefficient(9)
               + SH_C3_1 * d.x * d.y * d.z * sh_coefficient(10)
               + SH_C3_2 * d.y * (4.0 * zz - xx - yy) * sh_coefficient(11)
               + SH_C3_3 * d.z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh_coefficient(12)
               + SH_C3_4 * d.x * (4.0 * zz - xx - yy) * sh_coefficient(13)
               + SH_C3_5 * d.z * (xx - yy) * sh_coefficient(14)
               + SH_C3_6 * d.x * (xx - 3.0 * yy) * sh_coefficient(15);
        }
    }
    vec3 display = max(c + SH_COLOR_OFFSET, 0.0);
    return mix(pow((display + SRGB_OFFSET) / (1.0 + SRGB_OFFSET), vec3(SRGB_GAMMA)),
               display / SRGB_LINEAR_SLOPE, lessThanEqual(display, vec3(SRGB_DECODE_THRESHOLD)));
}

// The CoC-blurred kernel of a splat whose un-blurred footprint has covariance V0 (px^2) under a
// CoC disc of radius R (px). It is evaluated as amplitude * profile(a, b) with a^2 = d^T Q d
// (Q = the conic returned here as its inverse, the "shape"), b = the disc radius in kernel
// sigmas (returned in .w; 0: a Gaussian, profile = exp(-a^2/2)).
// Gaussian kernel: shape = V0 + (kappa R)^2 I, b = 0 (DESIGN §3), less the blur a coarse LOD
// node already carries in its own covariance (lod_blur_px2, clamped so the shape stays PSD).
// Disc kernel: V0 (*) disc_R is, for an isotropic V0 = s^2 I, exactly profile(r/s, R/s)
// (dofsplat.disc_profile). An anisotropic V0 is taken as an affine image of that isotropic case
// with the same second moment, V0 + R^2/4 I, and the disc's edge as sharp as an isotropic
// Gaussian of variance tr(V0)/2: b = R / sqrt(tr(V0)/2), shape = (V0 + R^2/4 I) / (1 + b^2/4).
// At R = 0 this is the un-blurred Gaussian; for isotropic V0 it is exact (its measured error
// for elongated footprints is beside KERNELS in dofsplat/constants.py). It keeps its radius whatever the LOD
// node (the blur's edge stays where the lens puts it): the node's Gaussian, part of V0, only
// softens that edge, within what LOD selection allows.
vec4 kernel_shape(mat2 V0, float coc_px, float lod_blur_px2) {
    if (!disc_kernel || coc_px <= 0.0) {
        float dof_variance = max((kappa * coc_px) * (kappa * coc_px) - lod_blur_px2, 0.0);
        return vec4(V0[0][0] + dof_variance, V0[0][1], V0[1][1] + dof_variance, 0.0);
    }
    float edge_variance = max(0.5 * (V0[0][0] + V0[1][1]), 1e-30);
    float b = min(coc_px / sqrt(edge_variance), DISC_RADIUS_SIGMAS_LIMIT);
    float shrink = 1.0 / (1.0 + 0.25 * b * b);
    float disc_variance = 0.25 * coc_px * coc_px;
    return vec4((V0[0][0] + disc_variance) * shrink, V0[0][1] * shrink,
                (V0[1][1] + disc_variance) * shrink, b);
}

// Disc kernel: what a coarse LOD node's footprint gains so that its tangent variance is at least
// LOD_NODE_OVERLAP times its isotropic LOD variance along each axis (px^2, the tangent-plane
// variance projected by the unit-tangent Jacobian). Why: nodes on their cell lattice tile only
// where they overlap enough, and the disc's sharp edge passes the ripple of too narrow
// Gaussians (dofsplat.constants.LOD_NODE_OVERLAP). Level 0 (LOD variance 0) gains nothing.
mat2 node_overlap_variance(mat2 J_unit, float len_u, float len_v, float coc_px) {
    if (!disc_kernel || coc_px <= 0.0) return mat2(0.0);
    vec2 add = max(LOD_NODE_OVERLAP * in_lod_variance - vec2(len_u * len_u, len_v * len_v), 0.0);
    return add.x * outerProduct(J_unit[0], J_unit[0]) + add.y * outerProduct(J_unit[1], J_unit[1]);
}

// The lens-shear weight slope (1/px): a blurred splat's kernel is weighted by
// max(1 + dot(d, slope), 0) at offset d from its centre. Why: the lens point u moves the splat's
// image by s u (s = the signed CoC radius), and where s varies across the surface the area the
// splat covers in that view is its centre-view area times 1 + u . grad(s); with the same weight
// in every view the splats of a surface whose blur changes from pixel to pixel (a receding floor)
// cover a pixel up to 1 + |grad R|^2 / 4 times instead of once. E[u | d] is d R / (R^2 + 4 s^2)
// (s^2 the footprint's mean variance) in the disc's own units, which gives the slope
//   grad R * R / (R^2 + 4 s^2),   grad R = (dR/dz) grad z = C sign(1/z - 1/P) n.xy / (eta n.p)
// on the splat's tangent plane (grad z = -z^2 n.xy / (eta n.p), C = coc_per_inverse_depth).
vec2 coc_weight_slope(vec3 eye, vec3 eye_normal, float z, float coc_px, mat2 V0) {
    float n_dot_p = dot(eye_normal, eye);
    if (coc_px <= 0.0 || abs(n_dot_p) < 1e-12 * length(eye)) return vec2(0.0);
    vec2 grad_coc = coc_per_inverse_depth * sign(1.0 / z - inverse_focus) * eye_normal.xy
                  / (eta * n_dot_p);
    // Beyond a slope of COC_SLOPE_LIMIT px per px the linearisation folds: keep it finite.
    float steep = length(grad_coc);
    grad_coc *= steep > COC_SLOPE_LIMIT ? COC_SLOPE_LIMIT / steep : 1.0;
    float mean_variance = 0.5 * (V0[0][0] + V0[1][1]);
    return grad_coc * coc_px / (coc_px * coc_px + 4.0 * mean_variance);
}

void main() {
    vec3 eye = (view_from_local * vec4(in_position, 1.0)).xyz;
    vec3 eu = mat3(view_from_local) * in_axis_u;
    vec3 ev = mat3(view_from_local) * in_axis_v;
    vec3 ew = mat3(view_from_local) * in_axis_w;
    float z = -eye.z;
    // Culled splats still get finite outputs: the maths below uses a depth clamped to near.
    float zc = max(z, near_depth);

    vec3 normal = cross(in_axis_u, in_axis_v);
    float normal_len = length(normal);
    normal = normal_len > 0.0 ? normal / normal_len : vec3(0.0, 0.0, 1.0);
    vec3 to_eye = normalize(eye_local - in_position);
    float facing = dot(normal, to_eye);
    if (facing < 0.0 && two_sided) { normal = -normal; facing = -facing; }

    // Culling: behind the camera or crossing the near plane, beyond far, back-facing.
    bool visible = z >= near_depth && z <= far_depth && (facing >= 0.0 || alpha_compositing);

    // J: tangent coordinates (in sigma units) -> pixels, the projection linearised at the centre.
    vec3 row_x = (eta / zc) * vec3(1.0, 0.0, eye.x / zc);
    vec3 row_y = (eta / zc) * vec3(0.0, 1.0, eye.y / zc);
    mat2 J = mat2(dot(row_x, eu), dot(row_y, eu), dot(row_x, ev), dot(row_y, ev));  // columns
    vec2 jw = vec2(dot(row_x, ew), dot(row_y, ew));
    float coc_px = coc_per_inverse_depth * abs(1.0 / zc - inverse_focus);
    // A coarse LOD node's own blur in pixels^2: lambda_max of J J^T for unit tangents times its
    // isotropic LOD variance (DESIGN §3 "LOD").
    float len_u = max(length(eu), 1e-30);
    float len_v = max(length(ev), 1e-30);
    mat2 J_unit = mat2(J[0] / len_u, J[1] / len_v);
    mat2 JJ_unit = J_unit * transpose(J_unit);
    float half_trace = 0.5 * (JJ_unit[0][0] + JJ_unit[1][1]);
    float lambda_max = half_trace + sqrt(max(half_trace * half_trace - determinant(JJ_unit), 0.0));
    // The EWA projection J (u u^T + v v^T + w w^T) J^T of the 3D Gaussian (w = 0: a surfel,
    // whose terms then add exact zeros), plus the prefilter and a coarse node's overlap.
    mat2 V0 = J * transpose(J) + outerProduct(jw, jw) + prefilter_variance * mat2(1.0)
            + node_overlap_variance(J_unit, len_u, len_v, coc_px);
    vec4 shape = kernel_shape(V0, coc_px, in_lod_variance * lambda_max);
    mat2 V = mat2(shape.x, shape.y, shape.y, shape.z);  // the kernel's shape, px^2
    float det_v = V[0][0] * V[1][1] - V[0][1] * V[1][0];
    // |det J| per unit tangent area: the axes carry the sigmas, so divide them out.
    float sigma_area = length(in_axis_u) * length(in_axis_v);
    float det_j_unit = sigma_area > 0.0 ? abs(determinant(J)) / sigma_area : 0.0;
    visible = visible && det_v > 0.0;

    vs_splat.center_px = project_px(vec3(eye.xy, -zc));
    vs_quad.screen_covariance = vec3(V[0][0], V[0][1], V[1][1]);
    vs_splat.conic = vec3(V[1][1], -V[0][1], V[0][0]) / det_v;
    // Alpha: peak 1 unblurred (3DGS's alpha = opacity G(d)); under blur the unblurred kernel's
    // integral, sqrt(det V0) / sqrt(det V). Surface: the area weight's share of coverage.
    vs_splat.amplitude = alpha_compositing ? sqrt(max(determinant(V0), 0.0) / det_v)
                       : in_area * det_j_unit
                         / (6.283185307179586 * sqrt(det_v) * KERNEL_TRUNCATED_MASS);
    vs_splat.disc_radius_sigmas = shape.w;
    vec3 eye_normal = mat3(view_from_local) * normal;
    // Alpha compositing keeps each splat's integrated opacity: no lens-shear weight.
    vs_splat.coc_weight_slope = alpha_compositing ? vec2(0.0)
                              : coc_weight_slope(eye, eye_normal, zc, coc_px, V0);
    vs_quad.half_extent_px = min((shape.w + KERNEL_CUTOFF_SIGMA) * sqrt(vec2(V[0][0], V[1][1])),
                                 MAX_BOUND_VIEWPORTS * viewport_px);
    visible = visible && all(lessThan(abs(vs_splat.center_px - 0.5 * viewport_px),
                                      0.5 * viewport_px + vs_quad.half_extent_px));

    // Same-surface depth range: the depth a splat spans at its viewing angle, plus the CoC in
    // scene units (a blurred splat must not split from its neighbours into another layer).
    // The extent is the disc plus the prefilter's fringe in scene units: beyond the disc a
    // fragment's depth is the rim's or the extrapolated plane's (fragment_depth_interval()),
    // which on a tilted surface are off by up to the fringe's width times tan(theta).
    float disc_radius = max(length(in_axis_u), length(in_axis_v)) / SIGMA_PER_RADIUS;
    float extent = disc_radius + RANGE_FRINGE_SIGMAS * sqrt(prefilter_variance) * zc / eta;
    float cos_theta = max(facing, 1e-6);
    float tan_theta = sqrt(max(1.0 - cos_theta * cos_theta, 0.0)) / cos_theta;
    float angle_factor = clamp(RANGE_TAN_FACTOR * tan_theta, RANGE_MIN_RADII, RANGE_MAX_RADII);
    float coc_extent = coc_px * zc / eta;  // the CoC radius in scene units
    // On the tangent plane (fragment_depth_interval()) a fragment's depth is the surface's own:
    // its neighbours' planes lie up to the plane deviation off it along the normal, that over
    // cos(theta) along the ray; at least one disc radius (a hidden surface a little below an
    // opaque flat one stays hidden), at most the angle-widened extent. Beyond the disc the
    // range grows by up to the rest of the extent at the viewing angle.
    float tangent_range = min(max(RANGE_DEVIATION_FACTOR * in_deviation / cos_theta,
                                  RANGE_MIN_RADII * disc_radius),
                              angle_factor * extent);
    vs_splat.depth_range = depth_range_scale * (tangent_range + RANGE_COC_FACTOR * coc_extent);
    vs_splat.fringe_depth_range = depth_range_scale
                                * max(angle_factor * extent - tangent_range, 0.0);
    // Merge range (the resolve's same-surface test): the depths a surface's own blurred
    // contributions to one pixel span, from splats up to a CoC radius away along its slope.
    vs_splat.merge_range = depth_range_scale * angle_factor * (extent + coc_extent);

    vs_splat.color = sh_count > 0 ? capture_color(-to_eye)
                   : alpha_compositing ? in_color : shade(normal, to_eye);
    vs_splat.opacity = in_opacity;
    vs_splat.view_depth = z;
    vs_splat.eye_position = eye;
    vs_splat.eye_axis_u = eu;
    vs_splat.eye_axis_v = ev;
    vs_quad.coc_radius_px = coc_px;
    vs_quad.visible = visible ? 1.0 : 0.0;
}

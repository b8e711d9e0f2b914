"""NumPy twin of the splat setup stage (shaders/splat.vert): per splat, culling, shading,
projection, the CoC-blurred screen kernel (shape, conic, amplitude, disc radius in kernel
sigmas), the screen bound and the same-surface depth range. Float64 throughout; the GPU computes
the same in float32.

In alpha mode (``View.alpha_compositing``) the same stage sets up a capture's Gaussians: no
culling but by depth and screen, colours from the SH coefficients (decoded to linear), no
lens-shear weight, and the amplitude that makes the unblurred kernel's peak 1 and keeps the
blurred one's integral: sqrt(det V0) / sqrt(det V)."""

import numpy as np

from dofsplat.captures import display_to_linear
from dofsplat.captures.sh import sh_to_display_color, view_directions
from dofsplat.constants import (
    COC_SLOPE_LIMIT,
    DISC_RADIUS_SIGMAS_LIMIT,
    KERNEL_CUTOFF_SIGMA,
    KERNEL_TRUNCATED_MASS,
    LOD_NODE_OVERLAP,
    MAX_BOUND_VIEWPORTS,
    RANGE_COC_FACTOR,
    RANGE_DEVIATION_FACTOR,
    RANGE_FRINGE_SIGMAS,
    RANGE_MAX_RADII,
    RANGE_MIN_RADII,
    RANGE_TAN_FACTOR,
    SIGMA_PER_RADIUS,
)
from dofsplat.screen_splats import DEFAULT_MATERIAL, Material, ScreenSplats
from dofsplat.view import View


def _rows(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return v @ m.T


def _normalize(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


def shade(splats: np.ndarray, normal: np.ndarray, to_eye: np.ndarray, view: View,
          material: Material) -> np.ndarray:
    """Per-surfel Phong (or the colour as is for unlit), as in splat.vert's shade()."""
    color = splats["color"].astype(np.float64)
    if view.shading == 0:
        return color
    position = splats["position"].astype(np.float64)
    out = view.ambient * color
    for vector, light_color in zip(view.light_vector, view.light_color, strict=True):
        if not light_color.any():
            continue
        if vector[3] > 0.5:
            to_light = _normalize(vector[:3] - position)
        else:
            to_light = -np.broadcast_to(vector[:3] / np.linalg.norm(vector[:3]), position.shape)
        lambert = np.maximum(np.sum(normal * to_light, axis=1), 0.0)
        half = _normalize(to_light + to_eye)
        spec = np.where(
            lambert > 0, np.maximum(np.sum(normal * half, axis=1), 0.0) ** material.shininess, 0
        )
        out += light_color * (lambert[:, None] * color + material.specular * spec[:, None])
    return out


def kernel_shape(vxx: np.ndarray, vxy: np.ndarray, vyy: np.ndarray, coc_px: np.ndarray,
                 lod_blur_px2: np.ndarray, view: View):
    """The blurred kernel's shape (Vxx, Vxy, Vyy) and its disc radius in kernel sigmas b, from
    the un-blurred footprint V0 and the CoC radius (px), as splat.vert's kernel_shape(): the
    Gaussian kernel adds (kappa R)^2 less a coarse node's own blur (b = 0); the disc kernel is
    the affine image of the isotropic disc (*) Gaussian with V0's second moment plus R^2/4 and
    b = R / sqrt(tr(V0) / 2)."""
    if not view.disc_kernel:
        dof = np.maximum((view.kappa * coc_px) ** 2 - lod_blur_px2, 0.0)
        return vxx + dof, vxy, vyy + dof, np.zeros_like(coc_px)
    disc = coc_px > 0
    edge_variance = np.maximum(0.5 * (vxx + vyy), 1e-30)
    b = np.where(disc, np.minimum(coc_px / np.sqrt(edge_variance), DISC_RADIUS_SIGMAS_LIMIT), 0.0)
    shrink = 1.0 / (1.0 + 0.25 * b * b)
    disc_variance = 0.25 * coc_px**2
    return (vxx + disc_variance) * shrink, vxy * shrink, (vyy + disc_variance) * shrink, b


def node_overlap_variance(lod_variance: np.ndarray, len_u: np.ndarray, len_v: np.ndarray,
                          coc_px: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
    """The tangent variances (scene units^2, along u and v) a coarse node's footprint gains
    under the disc kernel, as splat.vert's node_overlap_variance(): up to LOD_NODE_OVERLAP
    times its LOD variance along each axis (zero at level 0, for the Gaussian kernel and at
    R = 0)."""
    if not view.disc_kernel:
        return np.zeros_like(coc_px), np.zeros_like(coc_px)
    floor = np.where(coc_px > 0, LOD_NODE_OVERLAP * lod_variance, 0.0)
    return np.maximum(floor - len_u**2, 0.0), np.maximum(floor - len_v**2, 0.0)


def coc_weight_slope(eye: np.ndarray, eye_normal: np.ndarray, z: np.ndarray,
                     coc_px: np.ndarray, mean_variance: np.ndarray, view: View) -> np.ndarray:
    """The lens-shear weight slope of each splat, as splat.vert's coc_weight_slope()."""
    n_dot_p = np.sum(eye_normal * eye, axis=1)
    ok = (coc_px > 0) & (np.abs(n_dot_p) >= 1e-12 * np.linalg.norm(eye, axis=1))
    safe = np.where(ok, n_dot_p, 1.0)
    grad = (view.coc_per_inverse_depth * np.sign(1.0 / z - view.inverse_focus) / (
        view.eta * safe))[:, None] * eye_normal[:, :2]
    steep = np.linalg.norm(grad, axis=1)
    grad *= np.where(steep > COC_SLOPE_LIMIT, COC_SLOPE_LIMIT / np.maximum(steep, 1e-300), 1.0)[
        :, None]
    slope = grad * (coc_px / (coc_px**2 + 4.0 * mean_variance))[:, None]
    return np.where(ok[:, None], slope, 0.0)


def capture_color(position: np.ndarray, sh: np.ndarray, view: View) -> np.ndarray:
    """Linear colours of a capture's splats seen from the view's eye (splat.vert's
    capture_color()): the SH display colour along eye -> splat, sRGB-decoded."""
    return display_to_linear(sh_to_display_color(sh, view_directions(position, view.eye_local)))


def splat_setup(splats: np.ndarray, view: View, material: Material = DEFAULT_MATERIAL,
                sh: np.ndarray | None = None) -> ScreenSplats:
    """The setup stage for a structured array of splats (dofsplat.splats.SPLAT_DTYPE), with
    their SH coefficients (N, K, 3) for a capture's (None: the records' colour)."""
    position = splats["position"].astype(np.float64)
    axis_u = splats["axis_u"].astype(np.float64)
    axis_v = splats["axis_v"].astype(np.float64)
    m = view.view_from_local
    eye = _rows(m[:3, :3], position) + m[:3, 3]
    eu = _rows(m[:3, :3], axis_u)
    ev = _rows(m[:3, :3], axis_v)
    ew = _rows(m[:3, :3], splats["axis_w"].astype(np.float64))
    alpha = view.alpha_compositing
    z = -eye[:, 2]
    zc = np.maximum(z, view.near)

    normal = np.cross(axis_u, axis_v)
    normal_len = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(normal_len > 0, normal / np.where(normal_len > 0, normal_len, 1), [0, 0, 1])
    to_eye = _normalize(view.eye_local - position)
    facing = np.sum(normal * to_eye, axis=1)
    if material.two_sided:
        flip = facing < 0
        normal[flip] *= -1
        facing = np.abs(facing)
    visible = (z >= view.near) & (z <= view.far) & ((facing >= 0) | alpha)

    # J: tangent (sigma units) -> pixels, the projection linearised at the centre.
    scale = view.eta / zc
    jxu = scale * (eu[:, 0] + eye[:, 0] / zc * eu[:, 2])
    jyu = scale * (eu[:, 1] + eye[:, 1] / zc * eu[:, 2])
    jxv = scale * (ev[:, 0] + eye[:, 0] / zc * ev[:, 2])
    jyv = scale * (ev[:, 1] + eye[:, 1] / zc * ev[:, 2])
    jxw = scale * (ew[:, 0] + eye[:, 0] / zc * ew[:, 2])
    jyw = scale * (ew[:, 1] + eye[:, 1] / zc * ew[:, 2])
    coc_px = view.coc_per_inverse_depth * np.abs(1.0 / zc - view.inverse_focus)
    # LOD residual: lambda_max of J J^T for unit tangents times the node's LOD variance.
    len_u = np.maximum(np.linalg.norm(eu, axis=1), 1e-30)
    len_v = np.maximum(np.linalg.norm(ev, axis=1), 1e-30)
    unit_u = np.stack([jxu, jyu]) / len_u  # J's columns for unit tangents (px per unit)
    unit_v = np.stack([jxv, jyv]) / len_v
    a = unit_u[0] ** 2 + unit_v[0] ** 2
    b = unit_u[0] * unit_u[1] + unit_v[0] * unit_v[1]
    d = unit_u[1] ** 2 + unit_v[1] ** 2
    half_trace = 0.5 * (a + d)
    lambda_max = half_trace + np.sqrt(np.maximum(half_trace**2 - (a * d - b * b), 0.0))
    lod_variance = splats["lod_variance"][:, 0].astype(np.float64)
    # V0 = J (u u^T + v v^T + w w^T) J^T + prefilter + a coarse node's overlap: the EWA
    # projection of the 3D Gaussian (w = 0 for a surfel, whose terms then add exact zeros).
    add_u, add_v = node_overlap_variance(lod_variance, len_u, len_v, coc_px, view)
    v0xx = jxu**2 + jxv**2 + jxw**2 + view.prefilter_variance + add_u * unit_u[0] ** 2 \
        + add_v * unit_v[0] ** 2
    v0xy = jxu * jyu + jxv * jyv + jxw * jyw + add_u * unit_u[0] * unit_u[1] \
        + add_v * unit_v[0] * unit_v[1]
    v0yy = jyu**2 + jyv**2 + jyw**2 + view.prefilter_variance + add_u * unit_u[1] ** 2 \
        + add_v * unit_v[1] ** 2
    vxx, vxy, vyy, disc_sigmas = kernel_shape(
        v0xx, v0xy, v0yy, coc_px, lod_variance * lambda_max, view)
    if alpha:  # alpha compositing keeps each splat's integrated opacity: no lens-shear weight
        weight_slope = np.zeros((len(z), 2))
    else:
        weight_slope = coc_weight_slope(eye, _rows(m[:3, :3], normal), zc, coc_px,
                                        0.5 * (v0xx + v0yy), view)
    det_v = vxx * vyy - vxy**2
    visible &= det_v > 0
    safe_det = np.where(det_v > 0, det_v, 1.0)
    sigma_area = np.linalg.norm(axis_u, axis=1) * np.linalg.norm(axis_v, axis=1)
    det_j = np.abs(jxu * jyv - jxv * jyu)
    det_j_unit = np.where(sigma_area > 0, det_j / np.where(sigma_area > 0, sigma_area, 1), 0)
    area = splats["area"][:, 0].astype(np.float64)
    if alpha:  # peak 1 unblurred; under blur the integral of the unblurred kernel
        det_v0 = np.maximum(v0xx * v0yy - v0xy**2, 0.0)
        amplitude = np.sqrt(det_v0) / np.sqrt(safe_det)
    else:
        amplitude = area * det_j_unit / (2 * np.pi * np.sqrt(safe_det) * KERNEL_TRUNCATED_MASS)

    viewport = np.array([view.width, view.height], np.float64)
    center = 0.5 * viewport + view.eta * (eye[:, :2] / zc[:, None] + view.lens_shift)
    half = np.minimum(
        (disc_sigmas + KERNEL_CUTOFF_SIGMA)[:, None] * np.sqrt(np.stack([vxx, vyy], axis=1)),
        MAX_BOUND_VIEWPORTS * viewport,
    )
    visible &= np.all(np.abs(center - 0.5 * viewport) < 0.5 * viewport + half, axis=1)

    disc_radius = np.maximum(np.linalg.norm(axis_u, axis=1),
                             np.linalg.norm(axis_v, axis=1)) / SIGMA_PER_RADIUS
    extent = disc_radius + RANGE_FRINGE_SIGMAS * np.sqrt(view.prefilter_variance) * zc / view.eta
    cos_theta = np.maximum(facing, 1e-6)
    tan_theta = np.sqrt(np.maximum(1 - cos_theta**2, 0)) / cos_theta
    angle_factor = np.clip(RANGE_TAN_FACTOR * tan_theta, RANGE_MIN_RADII, RANGE_MAX_RADII)
    coc_extent = coc_px * zc / view.eta
    deviation = splats["deviation"][:, 0].astype(np.float64)
    tangent_range = np.minimum(np.maximum(RANGE_DEVIATION_FACTOR * deviation / cos_theta,
                                          RANGE_MIN_RADII * disc_radius), angle_factor * extent)
    depth_range = view.depth_range_scale * (tangent_range + RANGE_COC_FACTOR * coc_extent)
    fringe_depth_range = view.depth_range_scale * np.maximum(angle_factor * extent
                                                             - tangent_range, 0.0)
    merge_range = view.depth_range_scale * angle_factor * (extent + coc_extent)

    return ScreenSplats(
        center_px=center,
        screen_covariance=np.stack([vxx, vxy, vyy], axis=1),
        conic=np.stack([vyy, -vxy, vxx], axis=1) / safe_det[:, None],
        amplitude=amplitude,
        half_extent_px=half,
        color=(capture_color(position, sh, view) if sh is not None
               else splats["color"].astype(np.float64) if alpha
               else shade(splats, normal, to_eye, view, material)),
        opacity=splats["opacity"][:, 0].astype(np.float64),
        view_depth=z,
        depth_range=depth_range,
        fringe_depth_range=fringe_depth_range,
        merge_range=merge_range,
        eye_position=eye,
        eye_axis_u=eu,
        eye_axis_v=ev,
        coc_radius_px=coc_px,
        disc_radius_sigmas=disc_sigmas,
        coc_weight_slope=weight_slope,
        visible=visible,
    )

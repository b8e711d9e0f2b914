"""An independent ground truth for procedural scenes: a NumPy thin-lens ray tracer of the
analytic shapes (plane, sphere, box) that the surfels of :mod:`dofsplat.surfels.shapes` sample.

Why: method "accum" averages sheared pinhole *splat* renders, so it inherits splatting's own
errors (the soft, jittered edges of the surfel discs, per-surfel shading, the layer resolve).
Tracing the exact shapes through the exact thin lens gives the image the renderer should
approach, with no splat in it, so "fast", "postfilter" and "accum" can all be scored against it.

Conventions mirrored from the renderer, so that differences are the renderer's errors and not
bookkeeping:

- the image is (H, W, 4) float32 linear RGBA, rows top to bottom, RGB composited over
  ``render.background``, alpha = coverage (here: the fraction of a pixel's rays that hit);
- a lens sample is what :func:`dofsplat.view.make_view` builds for "accum": the eye moved to the
  lens point ``o`` (camera x and y, scene units) and the frustum sheared by
  ``lens_shift = o / P`` (shaders/common.glsl ``pixel_to_ray``), so every ray of a pixel meets the
  pinhole ray of that pixel position at view depth P (``P = inf``: parallel rays);
- window coordinates are GL's (y up, pixel centres at +0.5), the ray parameter is view depth, and
  hits outside [camera.near, camera.far] are clipped, as the renderer culls surfels;
- model space -> world as :func:`dofsplat.scene.transforms.transform_surfels`: p' = R (s p) + t
  with R = Rz Ry Rx (:func:`~dofsplat.scene.transforms.rotation_matrix`);
- a one-sided surface (``two_sided = false``) seen from behind is culled, as the renderer culls
  back-facing surfels (their normal away from the eye: here the ray's own lens point); a
  two-sided one is shaded with its normal flipped towards the eye;
- shading is splat.vert's ``shade()`` (Phong: ambient * colour + sum over lights of
  colour_l * (lambert * colour + specular * spec), the Blinn half vector with the unit vector
  to the eye, the specular term only where lambert > 0), evaluated at the hit with the analytic
  normal instead of per surfel; "unlit" returns the colour;
- checker patterns are the generators' own (model space: plane floor(x/s)+floor(z/s), box
  floor(x/s)+floor(y/s)+floor(z/s) with the face's coordinate exactly ±size/2 as its surfels
  have it, sphere longitude atan2(z, x) and latitude asin(y/r) in radians).

Only opaque procedural shapes can be traced: a model file, a capture, or opacity < 1 raises a
one-line :class:`~dofsplat.errors.DofsplatError` naming the model.
"""

import math
from dataclasses import dataclass

import numpy as np

from dofsplat.constants import MAX_LIGHTS
from dofsplat.errors import DofsplatError
from dofsplat.scene import Model, Scene
from dofsplat.scene.transforms import rotation_matrix
from dofsplat.surfels import shapes
from dofsplat.view import lens_samples as disc_lens_samples

#: Rays traced at once: bounds the float64 temporaries (about 0.5 KiB a ray at the peak).
DEFAULT_CHUNK_RAYS = 1 << 19
#: A direction component below this is replaced by it (signed), so the box's slabs never
#: divide by zero (0 * inf would make a NaN).
_TINY = 1e-300


@dataclass(frozen=True)
class _Primitive:
    """One model as an analytic shape, with its model -> world transform and material."""

    name: str
    kind: str  # "plane", "sphere" or "box"
    extent: np.ndarray  # plane (w/2, d/2), box half sizes (3,), sphere (r,)
    rotation: np.ndarray  # (3, 3) R, world = R (s p) + t
    translate: np.ndarray  # (3,)
    scale: float
    color: np.ndarray  # (3,) even parity (or the only colour)
    color2: np.ndarray  # (3,) odd parity
    checker: bool
    pattern_scale: float
    two_sided: bool
    specular: float
    shininess: float


def _primitive(model: Model) -> _Primitive:
    """The analytic shape of ``model``, or a one-line error why it cannot be traced."""
    if model.source is None:
        kind = ("a capture" if model.capture is not None
                else "surfels from a model file or code")
        raise DofsplatError(f"raytrace: model '{model.name}' is {kind}, not a procedural shape "
                            "(only a scene's plane, sphere and box can be ray traced)")
    if model.opacity < 1.0:
        raise DofsplatError(f"raytrace: model '{model.name}' has opacity {model.opacity:g} < 1 "
                            "(only opaque shapes can be ray traced)")
    src = model.source
    p = src.params
    if src.shape == "plane":
        size = np.asarray(p.get("size") or shapes.DEFAULT_PLANE_SIZE, np.float64)
        extent, default_scale = size / 2.0, float(size.max()) / shapes.DEFAULT_PATTERN_CELLS
    elif src.shape == "box":
        size = np.asarray(p.get("size") or shapes.DEFAULT_BOX_SIZE, np.float64)
        extent, default_scale = size / 2.0, float(size.max()) / shapes.DEFAULT_PATTERN_CELLS
    elif src.shape == "sphere":
        radius = p.get("radius", shapes.DEFAULT_SPHERE_RADIUS)
        extent, default_scale = np.array([float(radius)]), shapes.DEFAULT_SPHERE_PATTERN_SCALE
    else:
        raise DofsplatError(f"raytrace: model '{model.name}' has shape '{src.shape}', which the "
                            "ray tracer does not know")
    scale = p.get("pattern_scale")
    return _Primitive(
        name=model.name, kind=src.shape, extent=extent,
        rotation=rotation_matrix(src.rotate_deg), translate=np.asarray(src.translate, np.float64),
        scale=float(src.scale),
        color=np.asarray(p.get("color", shapes.DEFAULT_COLOR), np.float64),
        color2=np.asarray(p.get("color2", shapes.DEFAULT_COLOR2), np.float64),
        checker=p.get("pattern") == "checker",
        pattern_scale=float(default_scale if scale is None else scale),
        two_sided=model.two_sided, specular=model.specular, shininess=model.shininess)


# --- intersections (model space; t is the world ray's parameter, = view depth) ---------------


def _plane_hit(o: np.ndarray, d: np.ndarray, prim: _Primitive, two_sided: bool) -> np.ndarray:
    """t of the hit on the rectangle |x| <= w/2, |z| <= d/2 of y = 0 (inf: none). One-sided:
    only from the +y side (the renderer culls back-facing surfels)."""
    dy = d[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[:, 1] / dy
    x, z = o[:, 0] + t * d[:, 0], o[:, 2] + t * d[:, 2]
    ok = (np.abs(x) <= prim.extent[0]) & (np.abs(z) <= prim.extent[1]) & (dy != 0)
    if not two_sided:
        ok &= dy < 0
    return np.where(ok, t, np.inf)


def _sphere_hit(o: np.ndarray, d: np.ndarray, prim: _Primitive, two_sided: bool,
                near: float, far: float) -> np.ndarray:
    """t of the nearest visible root within [near, far] (inf: none). The far root faces away
    from the ray, so a one-sided sphere shows only the near one."""
    r = prim.extent[0]
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ij->i", o, d)
    c = np.einsum("ij,ij->i", o, o) - r * r
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    t1 = np.where(disc >= 0, (-b - root) / a, np.inf)
    t1 = np.where((t1 >= near) & (t1 <= far), t1, np.inf)
    if not two_sided:
        return t1
    t2 = np.where(disc >= 0, (-b + root) / a, np.inf)
    t2 = np.where((t2 >= near) & (t2 <= far), t2, np.inf)
    return np.minimum(t1, t2)


def _box_slabs(o: np.ndarray, d: np.ndarray, half: np.ndarray):
    """Per axis entry and exit parameters of the slabs |p_k| <= half_k."""
    safe = np.where(np.abs(d) < _TINY, np.where(d < 0, -_TINY, _TINY), d)
    inv = 1.0 / safe
    ta, tb = (-half - o) * inv, (half - o) * inv
    return np.minimum(ta, tb), np.maximum(ta, tb)


def _box_hit(o: np.ndarray, d: np.ndarray, prim: _Primitive, two_sided: bool,
             near: float, far: float) -> np.ndarray:
    """t of the nearest visible face hit within [near, far] (inf: none): the entry face, or for
    a two-sided box seen from inside, the exit face (which faces away from the ray otherwise)."""
    lo, hi = _box_slabs(o, d, prim.extent)
    t_in, t_out = lo.max(axis=1), hi.min(axis=1)
    hit = t_in <= t_out
    t1 = np.where(hit & (t_in >= near) & (t_in <= far), t_in, np.inf)
    if not two_sided:
        return t1
    t2 = np.where(hit & (t_out >= near) & (t_out <= far), t_out, np.inf)
    return np.minimum(t1, t2)


def _to_model(prim: _Primitive, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rays in the model's frame, p = R^T (p' - t) / s; the parameter t is unchanged."""
    m = prim.rotation / prim.scale
    return _rows_times(o - prim.translate, m), _rows_times(d, m)


def _rows_times(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v @ m`` for (N, 3) rows and a 3 x 3 matrix, as three scaled sums: matmul goes through
    BLAS, whose threads made it the tracer's slowest step (60 % of the time) on a shared CPU."""
    out = np.empty_like(v)
    for k in range(3):
        out[:, k] = v[:, 0] * m[0, k] + v[:, 1] * m[1, k] + v[:, 2] * m[2, k]
    return out


def _bounding_candidates(prim: _Primitive, o: np.ndarray, d: np.ndarray, dd: np.ndarray,
                         near: float) -> np.ndarray:
    """Indices of the rays that meet the primitive's bounding sphere beyond ``near``: only
    those are moved into its frame and intersected (most rays miss a small model)."""
    if prim.kind == "sphere":
        radius = prim.scale * prim.extent[0]
    else:
        radius = prim.scale * float(np.linalg.norm(prim.extent))
    oc = o - prim.translate
    b = np.einsum("ij,ij->i", oc, d)
    c = np.einsum("ij,ij->i", oc, oc) - (radius * (1.0 + 1e-9)) ** 2
    disc = b * b - dd * c
    far_root = (-b + np.sqrt(np.maximum(disc, 0.0))) / dd
    return np.flatnonzero((disc >= 0) & (far_root >= near))


def _intersect(prim: _Primitive, o_m: np.ndarray, d_m: np.ndarray, near: float,
               far: float) -> np.ndarray:
    if prim.kind == "plane":
        t = _plane_hit(o_m, d_m, prim, prim.two_sided)
        return np.where((t >= near) & (t <= far), t, np.inf)
    if prim.kind == "sphere":
        return _sphere_hit(o_m, d_m, prim, prim.two_sided, near, far)
    return _box_hit(o_m, d_m, prim, prim.two_sided, near, far)


def _surface(prim: _Primitive, o_m: np.ndarray, d_m: np.ndarray,
             t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model-space outward normal and surface colour (checker) at the hits ``t``."""
    p = o_m + t[:, None] * d_m
    if prim.kind == "plane":
        normal = np.broadcast_to(np.array([0.0, 1.0, 0.0]), p.shape)
        coords = p[:, [0, 2]]
    elif prim.kind == "sphere":
        normal = p / np.linalg.norm(p, axis=1, keepdims=True)
        longitude = np.arctan2(normal[:, 2], normal[:, 0])
        latitude = np.arcsin(np.clip(normal[:, 1], -1.0, 1.0))
        coords = np.stack([longitude, latitude], axis=1)
    else:
        # The face hit is the axis where |p_k| / half_k is largest; snap that coordinate to
        # exactly +-half_k, as the generator places the face's surfels (their checker parity
        # at a face lying on a cell boundary is that of the exact value).
        axis = np.argmax(np.abs(p) / prim.extent, axis=1)
        rows = np.arange(len(p))
        sign = np.where(p[rows, axis] >= 0, 1.0, -1.0)
        p = p.copy()
        p[rows, axis] = sign * prim.extent[axis]
        normal = np.zeros_like(p)
        normal[rows, axis] = sign
        coords = p
    color = np.broadcast_to(prim.color, p.shape)
    if prim.checker:
        cells = np.floor(coords / prim.pattern_scale).astype(np.int64)
        odd = (cells.sum(axis=1) % 2).astype(bool)
        color = np.where(odd[:, None], prim.color2, prim.color)
    return np.asarray(normal, np.float64), np.asarray(color, np.float64)


def _normalize(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


def _shade(scene: Scene, prim: _Primitive, position: np.ndarray, normal: np.ndarray,
           to_eye: np.ndarray, color: np.ndarray) -> np.ndarray:
    """splat.vert's shade() at each hit (world space), with the analytic normal."""
    if scene.render.shading == "unlit":
        return color
    out = scene.render.ambient * color
    for light in scene.lights[:MAX_LIGHTS]:
        light_color = np.asarray(light.color, np.float64) * light.intensity
        if not light_color.any():
            continue
        if light.position is not None:
            to_light = _normalize(np.asarray(light.position, np.float64) - position)
        else:
            direction = np.asarray(light.direction, np.float64)
            to_light = np.broadcast_to(-direction / np.linalg.norm(direction), position.shape)
        lambert = np.maximum(np.einsum("ij,ij->i", normal, to_light), 0.0)
        half = _normalize(to_light + to_eye)
        spec = np.where(lambert > 0,
                        np.maximum(np.einsum("ij,ij->i", normal, half), 0.0) ** prim.shininess,
                        0.0)
        out = out + light_color * (lambert[:, None] * color + prim.specular * spec[:, None])
    return out


# --- sampling ---------------------------------------------------------------------------------


def _pixel_offsets(count: int, pixels: int, rng: np.random.Generator) -> np.ndarray:
    """(pixels, count, 2) stratified positions inside each pixel, in [0, 1)^2 (a box filter):
    a jittered k x k grid when ``count`` = k^2, else a Latin hypercube (stratified in x and in
    y, the y strata shuffled per pixel)."""
    k = math.isqrt(count)
    if k * k == count:
        gx, gy = np.meshgrid(np.arange(k), np.arange(k))
        strata = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float64)
        return (strata[None] + rng.random((pixels, count, 2))) / k
    x = (np.arange(count)[None, :] + rng.random((pixels, count))) / count
    y = (rng.permuted(np.tile(np.arange(count), (pixels, 1)), axis=1)
         + rng.random((pixels, count))) / count
    return np.stack([x, y], axis=2)


def raytrace(scene: Scene, lens_samples: int = 256, pixel_samples: int = 4, seed: int = 0,
             *, chunk_rays: int = DEFAULT_CHUNK_RAYS) -> np.ndarray:
    """The thin-lens image of ``scene``'s analytic shapes: (H, W, 4) float32 linear RGBA, rows
    top to bottom, as :meth:`dofsplat.gl.renderer.Renderer.render` returns.

    Each pixel traces ``lens_samples`` x ``pixel_samples`` rays. The lens points are the set of
    "accum" (:func:`dofsplat.view.lens_samples` times the aperture radius), repeated
    ``pixel_samples`` times, each repeat turned by its own random angle about the lens centre
    (a turned Hammersley set is as stratified as the set); the pixel positions are one
    stratified set of as many points over the pixel (a box filter: a jittered k x k grid, else a
    Latin hypercube), and the two are paired by a random permutation per pixel. So every ray has
    its own pixel position (an in-focus surface, where the lens points converge, is
    supersampled by all the rays, not by ``pixel_samples``), and neither set's structure repeats
    from pixel to pixel. A pinhole lens (aperture 0) traces ``pixel_samples`` rays from the lens
    centre. Deterministic for a given ``seed`` and ``chunk_rays``.
    """
    return raytrace_with_noise(scene, lens_samples, pixel_samples, seed,
                               chunk_rays=chunk_rays)[0]


def untraceable_reason(scene: Scene) -> str | None:
    """Why the scene cannot be ray traced (the tracer's own one-line error), None if it can."""
    try:
        for model in scene.models:
            _primitive(model)
    except DofsplatError as err:
        return str(err)
    return None


def raytrace_with_noise(scene: Scene, lens_samples: int = 256, pixel_samples: int = 4,
                        seed: int = 0, *, chunk_rays: int = DEFAULT_CHUNK_RAYS,
                        ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`raytrace`'s image and, per pixel, the variance of its RGB mean (H, W, 3) as if
    the rays were independent: sample variance / rays. Stratification typically makes the real
    error smaller, so ``10 log10(1 / mean)`` is about a lower bound on the truth's own PSNR (its
    noise floor), which says how far a PSNR against it can be trusted."""
    if lens_samples < 1 or pixel_samples < 1:
        raise DofsplatError(f"raytrace: lens_samples and pixel_samples must be >= 1 "
                            f"(got {lens_samples}, {pixel_samples})")
    prims = [_primitive(m) for m in scene.models]
    cam, lens = scene.camera, scene.lens
    width, height, eta = cam.width, cam.height, cam.eta
    pinhole = lens.aperture_radius == 0.0
    base = (np.zeros((1, 2)) if pinhole
            else disc_lens_samples(lens_samples, seed) * lens.aperture_radius)
    n_lens = len(base)
    per_pixel = pixel_samples * n_lens
    pixels = width * height
    view = cam.view_matrix()
    world_from_camera = view[:3, :3].T  # columns: camera x, y, z axes in world coordinates
    eye = -world_from_camera @ view[:3, 3]
    background = np.asarray(scene.render.background, np.float64)
    image = np.zeros((pixels, 4), np.float64)
    noise = np.zeros((pixels, 3), np.float64)
    chunk_pixels = max(1, chunk_rays // per_pixel)
    for first in range(0, pixels, chunk_pixels):
        index = np.arange(first, min(first + chunk_pixels, pixels))
        n = len(index)
        rng = np.random.default_rng([seed, first])
        row, col = np.divmod(index, width)
        order = rng.permuted(np.broadcast_to(np.arange(per_pixel), (n, per_pixel)), axis=1)
        jitter = np.take_along_axis(_pixel_offsets(per_pixel, n, rng), order[..., None], axis=1)
        # GL window coordinates (y up) of each ray's pixel position: row 0 is the top row.
        px = col[:, None] + jitter[..., 0]
        py = (height - 1 - row)[:, None] + jitter[..., 1]
        angle = rng.uniform(0.0, 2.0 * math.pi, (n, pixel_samples, 1))
        cos, sin = np.cos(angle), np.sin(angle)
        ox = (cos * base[:, 0] - sin * base[:, 1]).reshape(n, per_pixel)
        oy = (sin * base[:, 0] + cos * base[:, 1]).reshape(n, per_pixel)
        # pixel_to_ray of the sheared view, from the lens point: direction z = -1, so t = depth.
        dx = (px - 0.5 * width) / eta - ox * lens.inverse_focus
        dy = (py - 0.5 * height) / eta - oy * lens.inverse_focus
        d_cam = np.stack([dx.ravel(), dy.ravel(), -np.ones(dx.size)], axis=1)
        o_cam = np.stack([ox.ravel(), oy.ravel(), np.zeros(ox.size)], axis=1)
        origin = eye + _rows_times(o_cam, world_from_camera.T)
        direction = _rows_times(d_cam, world_from_camera.T)
        rgb = np.broadcast_to(background, origin.shape).copy()
        hit = _trace(scene, prims, origin, direction, rgb)
        samples = rgb.reshape(n, per_pixel, 3)
        image[index, :3] = samples.mean(axis=1)
        image[index, 3] = hit.reshape(n, per_pixel).mean(axis=1)
        noise[index] = samples.var(axis=1) / per_pixel
    return (image.reshape(height, width, 4).astype(np.float32),
            noise.reshape(height, width, 3))


def _trace(scene: Scene, prims: list[_Primitive], origin: np.ndarray, direction: np.ndarray,
           rgb: np.ndarray) -> np.ndarray:
    """Nearest hit of every ray over all primitives; shades the hits into ``rgb`` (which holds
    the background) and returns the hit mask."""
    near, far = scene.camera.near, scene.camera.far
    best = np.full(len(origin), np.inf)
    which = np.full(len(origin), -1, np.int64)
    dd = np.einsum("ij,ij->i", direction, direction)
    for k, prim in enumerate(prims):
        rays = _bounding_candidates(prim, origin, direction, dd, near)
        o_m, d_m = _to_model(prim, origin[rays], direction[rays])
        t = _intersect(prim, o_m, d_m, near, far)
        closer = t < best[rays]
        best[rays[closer]] = t[closer]
        which[rays[closer]] = k
    for k, prim in enumerate(prims):
        rays = np.flatnonzero(which == k)
        if not len(rays):
            continue
        o_m, d_m = _to_model(prim, origin[rays], direction[rays])
        t = best[rays]
        normal_m, color = _surface(prim, o_m, d_m, t)
        normal = _rows_times(normal_m, prim.rotation.T)
        to_eye = _normalize(-direction[rays])
        facing = np.einsum("ij,ij->i", normal, to_eye)
        normal = np.where((facing < 0)[:, None], -normal, normal)  # two-sided: towards the eye
        position = origin[rays] + t[:, None] * direction[rays]
        rgb[rays] = _shade(scene, prim, position, normal, to_eye, color)
    return which >= 0

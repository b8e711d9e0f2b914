// A depth slab's pinhole image spread by its CoC discs (AlphaPass; NumPy twin:
// dofsplat.reference.alpha.slab_gather). The slab's splats were composited unblurred, in
// order, into a guard-banded image (alpha_composite.frag: (C, A) = (sum T alpha c, A) and
// sum T alpha z). Pixel j of it spreads over pixel i with w = disc_cover(|i - j|, R_j) /
// lattice_area(R_j), R_j the CoC radius of its mean depth, so that the slab's coverage and
// colour are blurred as the lens blurs them, each by its own depth's disc, energy kept (inside
// a surface the coverage stays 1). Why not the blurred splats themselves: blurred, a splat's
// lowered peak makes it a veil, and no weight per splat gives the pinhole image's colour where
// splats overlap in order (a mottled floor, a sphere's far side showing through its near one).
// Sums: (sum w C, sum w A) and (sum w A z, sum w A t, 0, 0), t the previous slab's pinhole
// transmittance at j right behind another slab (after_slab; 1 otherwise): the share of this
// slab beside that one, which alpha_slab_resolve.frag adds to it (its seam).
#define LATTICE_AREA_TABLE 1
#include "disc_gather.glsl"

uniform sampler2D pinhole_color;     // (sum T alpha c, A), guard-banded
uniform sampler2D pinhole_depth;     // (sum T alpha z, 0, 0, A)
uniform sampler2D previous_color;    // the previous slab's (sum T alpha c, A)
uniform bool after_slab;
uniform int guard_px;                // the band: pixel i of the view is i + guard_px here
uniform float reach_px;              // the slab's largest CoC radius
uniform float coc_per_inverse_depth; // eta * aperture radius
uniform float inverse_focus;

layout(location = 0) out vec4 out_color;  // (sum w C, sum w A)
layout(location = 1) out vec4 out_depth;  // (sum w A z, sum w A t, 0, 0)

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy) + guard_px;
    float reach2 = (reach_px + 0.5) * (reach_px + 0.5);  // disc_cover > 0 needs dist < r + 1/2
    int k = int(ceil(reach_px + 0.5)) - 1;
    vec4 color_sums = vec4(0.0);
    vec2 depth_sums = vec2(0.0);
    for (int dy = -k; dy <= k; ++dy) {
        int span = int(sqrt(max(reach2 - float(dy * dy), 0.0)));
        for (int dx = -span; dx <= span; ++dx) {
            ivec2 other = pixel + ivec2(dx, dy);
            vec4 color = texelFetch(pinhole_color, other, 0);
            if (color.a <= 0.0) continue;
            float depth = texelFetch(pinhole_depth, other, 0).r;  // A times the mean depth
            float radius = clamp(coc_per_inverse_depth * abs(color.a / depth - inverse_focus),
                                 POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX);
            float cover = disc_cover(sqrt(float(dx * dx + dy * dy)), radius);
            if (cover <= 0.0) continue;
            float w = cover / lattice_area(radius);
            float beside = after_slab ? 1.0 - texelFetch(previous_color, other, 0).a : 1.0;
            color_sums += w * color;
            depth_sums += w * vec2(depth, color.a * beside);
        }
    }
    out_color = color_sums;
    out_depth = vec4(depth_sums, 0.0, 0.0);
}

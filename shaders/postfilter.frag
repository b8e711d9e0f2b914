// Postfilter depth of field (method "postfilter"; NumPy twin: dofsplat.reference.postfilter).
// The classic image-space baseline: blur the pinhole image per pixel by the circle of confusion
// (CoC) of its depth, as a scatter-as-gather. Neighbour j contributes to pixel i when its own
// CoC disc covers i: weight = disc_cover(|i - j|, R_j) / disc_area(R_j), so that each neighbour
// spreads the same energy whatever its blur. Intensity leakage is limited by the usual depth
// rule: a neighbour behind the centre (smaller inverse depth) uses min(R_j, R_i), so a blurred
// background does not smear over a sharp foreground. The sums are normalised by the total weight.
//
// One file, four fullscreen stages (selected by the loader's defines), all in GL orientation:
//   STAGE_COC          per pixel (inverse view depth, CoC radius), empty pixels at infinity;
//   STAGE_TILE_MAX     per POSTFILTER_TILE_PX square tile, the largest radius in it;
//   STAGE_TILE_WINDOW  per tile, the largest radius of any tile whose discs can reach it;
//   STAGE_GATHER       per pixel, every pixel of the disc of the tile's window radius.
// The tile window only bounds the loop (no CPU read-back, small loops where the image is sharp);
// a neighbour outside it cannot reach the pixel, so the result is that of a global window.

#include "disc_gather.glsl"

const float PI = 3.14159265358979;

layout(location = 0) out vec4 out_value;

// The pixel-lattice area of that disc: pi r^2 plus the constant that makes the smallest disc
// (r = POSTFILTER_MIN_RADIUS_PX = 1/2, the pixel itself) weigh exactly 1; within 4 % of the
// lattice sum of disc_cover at every r (0.1 % above 10 px).
float disc_area(float r) {
    return PI * r * r + (1.0 - 0.25 * PI);
}

#if defined(STAGE_COC)
// Inputs: the first layer's sums (sum rho c, sum rho) and (sum rho depth, ...).
uniform sampler2D layer_color_weight;
uniform sampler2D layer_depth_opacity_range;
uniform float coc_per_inverse_depth;  // eta * aperture radius
uniform float inverse_focus;          // 1 / P, 0 for focus at infinity

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float weight = texelFetch(layer_color_weight, pixel, 0).a;
    // No surface: background at infinite depth. Inverse depth keeps infinity finite (0) and
    // orders pixels the same way (behind = smaller inverse depth).
    float inverse_depth = 0.0;
    if (weight >= EMPTY_COVERAGE) {
        inverse_depth = weight / texelFetch(layer_depth_opacity_range, pixel, 0).r;
    }
    float radius = coc_per_inverse_depth * abs(inverse_depth - inverse_focus);
    radius = clamp(radius, POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX);
    out_value = vec4(inverse_depth, radius, 0.0, 0.0);
}

#elif defined(STAGE_TILE_MAX)
uniform sampler2D coc;  // (inverse depth, radius) per pixel

void main() {
    float largest = largest_in_tile(coc, ivec2(gl_FragCoord.xy), POSTFILTER_TILE_PX, 1);
    out_value = vec4(largest, 0.0, 0.0, 0.0);
}

#elif defined(STAGE_TILE_WINDOW)
uniform sampler2D tile_max;  // largest radius per tile

void main() {
    ivec2 tiles = textureSize(tile_max, 0);
    ivec2 tile = ivec2(gl_FragCoord.xy);
    float window = 0.0;
    for (int ny = -POSTFILTER_TILE_REACH; ny <= POSTFILTER_TILE_REACH; ++ny) {
        for (int nx = -POSTFILTER_TILE_REACH; nx <= POSTFILTER_TILE_REACH; ++nx) {
            ivec2 other = tile + ivec2(nx, ny);
            if (any(lessThan(other, ivec2(0))) || any(greaterThanEqual(other, tiles))) continue;
            float radius = texelFetch(tile_max, other, 0).r;
            // The nearest two pixel centres of the two tiles, per axis (0 for the same row).
            vec2 gap = vec2(max(abs(ivec2(nx, ny)) - 1, 0) * POSTFILTER_TILE_PX
                            + min(abs(ivec2(nx, ny)), 1));
            if (length(gap) < radius + 0.5) window = max(window, radius);
        }
    }
    out_value = vec4(window, 0.0, 0.0, 0.0);
}

#elif defined(STAGE_GATHER)
uniform sampler2D source_image;  // the resolved pinhole image, RGBA
uniform sampler2D coc;           // (inverse depth, radius) per pixel
uniform sampler2D tile_window;   // per tile: the largest radius that can reach it

void main() {
    ivec2 size = textureSize(coc, 0);
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec2 centre = texelFetch(coc, pixel, 0).rg;
    float window = texelFetch(tile_window, pixel / POSTFILTER_TILE_PX, 0).r;
    float reach2 = (window + 0.5) * (window + 0.5);  // disc_cover > 0 needs dist < r + 1/2
    int k = int(ceil(window + 0.5)) - 1;
    vec4 sum = vec4(0.0);
    float weight_sum = 0.0;
    for (int dy = max(-k, -pixel.y); dy <= min(k, size.y - 1 - pixel.y); ++dy) {
        int span = int(sqrt(max(reach2 - float(dy * dy), 0.0)));
        for (int dx = max(-span, -pixel.x); dx <= min(span, size.x - 1 - pixel.x); ++dx) {
            ivec2 other = pixel + ivec2(dx, dy);
            vec2 neighbour = texelFetch(coc, other, 0).rg;
            float radius = neighbour.x < centre.x ? min(neighbour.y, centre.y) : neighbour.y;
            float cover = disc_cover(sqrt(float(dx * dx + dy * dy)), radius);
            if (cover > 0.0) {
                float weight = cover / disc_area(radius);
                sum += weight * texelFetch(source_image, other, 0);
                weight_sum += weight;
            }
        }
    }
    // The centre pixel always contributes (radius >= 1/2, cover 1), so weight_sum > 0.
    out_value = sum / weight_sum;
}
#endif

// The soft-edged CoC disc an image-space gather spreads a pixel over (postfilter.frag,
// alpha_slab_gather.frag; NumPy twin: dofsplat.disc_gather), and the tile bound of its reach.

// Weight of a disc of radius r at distance `dist` of its centre: 1 inside r - 1/2, 0 beyond
// r + 1/2, linear in between (a soft 1-px edge, so the blur does not alias as r varies).
float disc_cover(float dist, float r) {
    return clamp(r + 0.5 - dist, 0.0, 1.0);
}

// The largest value of component `component` of `radii` over the tile_px x tile_px texels of
// tile `tile` (clipped at the texture's edge): the widest disc a tile holds, which bounds how
// far a gather near it must reach (postfilter.frag's STAGE_TILE_MAX, alpha_slab_reach.frag).
float largest_in_tile(sampler2D radii, ivec2 tile, int tile_px, int component) {
    ivec2 size = textureSize(radii, 0);
    ivec2 first = tile * tile_px;
    ivec2 last = min(first + tile_px, size) - 1;
    float largest = 0.0;
    for (int y = first.y; y <= last.y; ++y) {
        for (int x = first.x; x <= last.x; ++x) {
            largest = max(largest, texelFetch(radii, ivec2(x, y), 0)[component]);
        }
    }
    return largest;
}

#ifdef LATTICE_AREA_TABLE
// The exact lattice sum of disc_cover (dofsplat.disc_gather.lattice_area_table: one row, radii
// from POSTFILTER_MIN_RADIUS_PX in steps of DISC_AREA_STEP), linear between entries: divided
// by it a disc spreads exactly its pixel's energy, so that a gathered coverage stays 1 inside a
// surface.
uniform sampler2D lattice_area_table;

float lattice_area(float r) {
    int last = textureSize(lattice_area_table, 0).x - 1;
    float at = (clamp(r, POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX)
                - POSTFILTER_MIN_RADIUS_PX) / DISC_AREA_STEP;
    int low = min(int(floor(at)), last - 1);
    float frac = at - float(low);
    return mix(texelFetch(lattice_area_table, ivec2(low, 0), 0).r,
               texelFetch(lattice_area_table, ivec2(low + 1, 0), 0).r, frac);
}
#endif

#ifdef SLAB_LEVELS
// A depth slab's pyramid (dofsplat.disc_gather; twins in dofsplat.reference.alpha). A texel's
// sums are (sum C, sum A) and (sum A z, sum A t, 0, 0).

// CoC radius (px) of a texel's mean depth; POSTFILTER_MIN_RADIUS_PX where nothing covers it.
float slab_radius_px(vec4 color_sums, vec4 depth_sums, float coc_per_inverse_depth,
                     float inverse_focus) {
    if (color_sums.a <= 0.0 || depth_sums.r == 0.0) return POSTFILTER_MIN_RADIUS_PX;
    return clamp(coc_per_inverse_depth * abs(color_sums.a / depth_sums.r - inverse_focus),
                 POSTFILTER_MIN_RADIUS_PX, POSTFILTER_MAX_RADIUS_PX);
}

// The share of a texel of CoC radius `radius_px` at `level` that moves up to the next level:
// 0 below the last ALPHA_SLAB_LEVEL_BLEND octave of the level's radii, rising linearly to 1 at
// its end; 0 at the top level.
float level_up_share(float radius_px, int level, int top_level) {
    if (level >= top_level) return 0.0;
    float octave = log2(radius_px / ALPHA_SLAB_LEVEL_RADIUS_PX) - float(level + 1);
    return clamp(octave / ALPHA_SLAB_LEVEL_BLEND + 1.0, 0.0, 1.0);
}
#endif

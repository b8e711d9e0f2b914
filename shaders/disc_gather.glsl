// The soft-edged CoC disc an image-space gather spreads a pixel over (postfilter.frag,
// alpha_slab_gather.frag; NumPy twin: dofsplat.disc_gather).

// Weight of a disc of radius r at distance `dist` of its centre: 1 inside r - 1/2, 0 beyond
// r + 1/2, linear in between (a soft 1-px edge, so the blur does not alias as r varies).
float disc_cover(float dist, float r) {
    return clamp(r + 0.5 - dist, 0.0, 1.0);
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

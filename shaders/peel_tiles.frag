// The peel mask's tiles (NumPy twin: dofsplat.reference.peel_mask.mask_tiles): per square of
// MASK_TILE_PX pixels, the greatest mask value in it, drawn at tile resolution after each update
// of the mask. splat_quad.vert skips a quad whose tiles say that no pixel under it is open.
uniform sampler2D peel_mask;  // the depth texture, read as values (no comparison)

layout(location = 0) out float out_greatest;

void main() {
    ivec2 size = textureSize(peel_mask, 0);
    ivec2 lo = ivec2(gl_FragCoord.xy) * MASK_TILE_PX;
    ivec2 hi = min(lo + MASK_TILE_PX, size);
    float greatest = 0.0;
    for (int y = lo.y; y < hi.y; ++y) {
        for (int x = lo.x; x < hi.x; ++x) {
            greatest = max(greatest, texelFetch(peel_mask, ivec2(x, y), 0).r);
        }
    }
    out_greatest = greatest;
}

// Level 0 of a depth slab's pyramid (AlphaPass; NumPy twin: dofsplat.reference.alpha.
// slab_sources), at the guard-banded size: the slab's pinhole image (alpha_composite.frag:
// (sum T alpha c, A) and sum T alpha z) as sums (C, A) and (A z, A t, 0, 0), t the previous
// slab's pinhole transmittance at the pixel right behind another slab (after_slab; 1
// otherwise): the share of this slab beside that one, which alpha_slab_resolve.frag adds to it.
uniform sampler2D pinhole_color;   // (sum T alpha c, A)
uniform sampler2D pinhole_depth;   // (sum T alpha z, 0, 0, A)
uniform sampler2D previous_color;  // the previous slab's pinhole (sum T alpha c, A)
uniform bool after_slab;

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 color = texelFetch(pinhole_color, pixel, 0);
    float beside = after_slab ? 1.0 - texelFetch(previous_color, pixel, 0).a : 1.0;
    out_color = color;
    out_depth = vec4(texelFetch(pinhole_depth, pixel, 0).r, color.a * beside, 0.0, 0.0);
}

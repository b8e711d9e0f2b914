// Peel mask (NumPy twin: dofsplat.reference.peel_mask.peel_mask), a fullscreen pass after the
// visibility pass of layer i, when another may follow, that writes the depth texture the later
// visibility passes test their quads against (dofsplat.constants MASK_*). Where layer i's bound
// is empty nothing is written (the pixel was finished before, or for the first layer the mask's
// clear, mask_finished_depth(0)). Elsewhere finished_depth where no fragment that bounds the
// layer lies beyond the bound (its near end not within it, as taken_by_earlier_layer() tests in
// the next pass), else MASK_OPEN; after the first layer only where the mask is open (depth test
// LEQUAL).
#include "common.glsl"

uniform sampler2D layer_bound;        // layer i's visibility bound
uniform sampler2D farthest_near_end;  // -(the farthest near end), visibility.frag
uniform float finished_depth;         // mask_finished_depth(i)

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float bound = texelFetch(layer_bound, pixel, 0).r;
    if (bound >= EMPTY_DEPTH) discard;
    bool beyond = -texelFetch(farthest_near_end, pixel, 0).r > bound;
    gl_FragDepth = beyond ? MASK_OPEN : finished_depth;
}

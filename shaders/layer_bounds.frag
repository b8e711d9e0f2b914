// Gathers the visibility bounds of a group of LAYERS_PER_PASS layers (2 to 4) into the channels
// of one RGBA32F texture before the group's accumulation pass (NumPy twin: the bounds as a
// list, dofsplat.reference.passes.accumulation_pass). Why: the accumulation pass assigns each
// fragment to a layer by its bounds, and one fetch of the four is much cheaper per fragment
// than one fetch of each, while this pass costs one fetch of each per pixel (llvmpipe, default
// scene 400x300: frames 1.12-1.16x as fast blurred, 1.04-1.07x pinhole).
#include "common.glsl"

uniform sampler2D layer_bound[LAYERS_PER_PASS];

out vec4 out_bounds;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    out_bounds = vec4(EMPTY_DEPTH);
    for (int i = 0; i < LAYERS_PER_PASS; ++i) {
        out_bounds[i] = texelFetch(layer_bound[i], pixel, 0).r;
    }
}

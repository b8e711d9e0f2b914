// The setup pass's compaction (per view, captured by transform feedback): passes each visible
// splat's setup outputs on as one point and drops the culled ones, so the buffer the layer passes
// draw from holds only splats that make fragments, in draw-list order. keep_culled passes every
// splat on (the read-back of every record for tests, Renderer.setup).
#include "common.glsl"

layout(points) in;
layout(points, max_vertices = 1) out;

uniform bool keep_culled;

in SplatFragmentInputs vs_splat[];
in SplatQuadInputs vs_quad[];

out SplatFragmentInputs setup_splat;
out SplatQuadInputs setup_quad;

void main() {
    if (vs_quad[0].visible < 0.5 && !keep_culled) return;
    setup_splat = vs_splat[0];
    setup_quad = vs_quad[0];
    EmitVertex();
    EndPrimitive();
}

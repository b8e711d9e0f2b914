// Resolve pass (NumPy twin: dofsplat.reference.passes.resolve_pass). Per pixel, front to back:
// normalise each layer (colour = sum rho c / sum rho), merge consecutive layers of one surface
// (mean depths closer than LAYER_MERGE_RANGES times their summed mean merge ranges, and
// coverages that add up to at most 1 + MERGE_COVERAGE_SLACK: a receding or blurred surface
// spans several layers whose pieces add up to its coverage, and compositing those "over" each
// other would darken it, while two surfaces each covering the pixel are an occlusion), then
// composite the merged surfaces over the background with
// alpha = clamp(sum rho, 0, 1) * opacity. A layer too faint to place (sum rho below
// EMPTY_COVERAGE: a few far kernel tails, such as a small bright point's bokeh) decides no merge:
// its light joins the surface open in front of it, or is composited alone.
// Colour and coverage come from the (sum rho c, sum rho) target, which may be float16; which
// layers are present and which merge, and the mean depth, range and opacity, come from the
// float32 (sum rho z, sum rho opacity, sum rho merge range, sum rho) target alone, so the precision
// of the first never changes the layer structure.

uniform sampler2D layer_color_weight[MAX_LAYERS];
uniform sampler2D layer_depth_opacity_range[MAX_LAYERS];
uniform int layer_count;
uniform bool single_layer_resolve;  // one layer: coverage >= OPAQUE_COVERAGE is opaque
uniform vec3 background;

layout(location = 0) out vec4 out_image;

vec3 composited = vec3(0.0);
float transmittance = 1.0;

void composite(vec4 color_weight, vec4 depth_opacity_range) {
    float weight = color_weight.a;
    float coverage = single_layer_resolve ? weight / OPAQUE_COVERAGE : weight;
    float alpha = clamp(coverage, 0.0, 1.0) * (depth_opacity_range.y / depth_opacity_range.w);
    // A float16 sum can stay 0 where the float32 one is not (fragments below its smallest step).
    vec3 color = weight > 0.0 ? color_weight.rgb / weight : vec3(0.0);
    composited += transmittance * alpha * color;
    transmittance *= 1.0 - alpha;
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 group_cw = vec4(0.0);
    vec4 group_dor = vec4(0.0);
    for (int i = 0; i < MAX_LAYERS; ++i) {
        if (i >= layer_count) break;
        vec4 cw = texelFetch(layer_color_weight[i], pixel, 0);
        vec4 dor = texelFetch(layer_depth_opacity_range[i], pixel, 0);
        if (dor.w <= 0.0) continue;
        if (dor.w < EMPTY_COVERAGE) {
            if (group_dor.w > 0.0) {
                group_cw += cw;
                group_dor += dor;
            } else {
                composite(cw, dor);
            }
            continue;
        }
        bool same_surface = group_dor.w > 0.0
            && dor.x / dor.w - group_dor.x / group_dor.w
               <= LAYER_MERGE_RANGES * (dor.z / dor.w + group_dor.z / group_dor.w)
            && group_dor.w + dor.w <= 1.0 + MERGE_COVERAGE_SLACK;
        if (!same_surface && group_dor.w > 0.0) {
            composite(group_cw, group_dor);
            group_cw = vec4(0.0);
            group_dor = vec4(0.0);
        }
        group_cw += cw;
        group_dor += dor;
    }
    if (group_dor.w > 0.0) composite(group_cw, group_dor);
    out_image = vec4(composited + transmittance * background, 1.0 - transmittance);
}

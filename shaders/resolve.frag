// Resolve pass (NumPy twin: dofsplat.reference.passes.resolve_pass). Per pixel, front to back:
// normalise each layer (colour = sum rho c / sum rho), merge consecutive layers of one surface
// (mean depths closer than LAYER_MERGE_RANGES times their summed mean ranges: a receding or
// blurred surface spans several layers, and compositing those "over" each other would darken
// it), then composite the merged surfaces over the background with
// alpha = clamp(sum rho, 0, 1) * opacity.

uniform sampler2D layer_color_weight[MAX_LAYERS];
uniform sampler2D layer_depth_opacity_range[MAX_LAYERS];
uniform int layer_count;
uniform bool single_layer_resolve;  // one layer: coverage >= OPAQUE_COVERAGE is opaque
uniform vec3 background;

layout(location = 0) out vec4 out_image;

vec3 composited = vec3(0.0);
float transmittance = 1.0;

void composite(vec4 color_weight, vec3 depth_opacity_range) {
    float weight = color_weight.a;
    float coverage = single_layer_resolve ? weight / OPAQUE_COVERAGE : weight;
    float alpha = clamp(coverage, 0.0, 1.0) * (depth_opacity_range.y / weight);
    composited += transmittance * alpha * (color_weight.rgb / weight);
    transmittance *= 1.0 - alpha;
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 group_cw = vec4(0.0);
    vec3 group_dor = vec3(0.0);
    for (int i = 0; i < MAX_LAYERS; ++i) {
        if (i >= layer_count) break;
        vec4 cw = texelFetch(layer_color_weight[i], pixel, 0);
        vec3 dor = texelFetch(layer_depth_opacity_range[i], pixel, 0).xyz;
        if (cw.a < EMPTY_COVERAGE) continue;
        bool same_surface = group_cw.a >= EMPTY_COVERAGE
            && dor.x / cw.a - group_dor.x / group_cw.a
               <= LAYER_MERGE_RANGES * (dor.z / cw.a + group_dor.z / group_cw.a);
        if (!same_surface && group_cw.a >= EMPTY_COVERAGE) {
            composite(group_cw, group_dor);
            group_cw = vec4(0.0);
            group_dor = vec3(0.0);
        }
        group_cw += cw;
        group_dor += dor;
    }
    if (group_cw.a >= EMPTY_COVERAGE) composite(group_cw, group_dor);
    out_image = vec4(composited + transmittance * background, 1.0 - transmittance);
}

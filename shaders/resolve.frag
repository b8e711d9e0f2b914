// Resolve pass (NumPy twin: dofsplat.reference.passes.resolve_pass). Per pixel, front to back:
// normalise each layer (colour = sum rho c / sum rho), group consecutive layers of one surface
// (a layer joins the open group when its mean depth lies within LAYER_MERGE_RANGES times its and
// the group's link layer's summed mean merge ranges), and composite the groups over the
// background. The link is the group's last layer of at least LAYER_LINK_COVERAGE times the
// previous link's coverage: a receding surface split over many layers stays one group whatever
// their count, where the mean of its nearer layers would lag behind its deepest one (a blurred
// floor meeting a wall, with LOD, joined the wall on one row and not the next), while a faint
// piece between two surfaces does not link them. Inside a group the layers' coverages are
// disjoint areas of the pixel, taken front to back: a layer adds min(sum rho, what its group
// leaves free), so the pieces of a receding or blurred surface split over layers add up to its
// coverage (compositing them "over" each other would darken it), while a piece behind one that
// already covers the pixel adds nothing (occlusion), and between the two the share goes over
// smoothly: no coverage threshold decides, so no line shows where one was crossed. A group
// composites with alpha = its area * its area-weighted opacity.
// The same-surface test is a threshold. Where the layer behind is much more blurred than the
// link it is tested against (its merge range MERGE_FADE_RANGE_RATIO_FROM .. _FULL times the
// link's), its surface does not switch from "taking the free area" to "over" where its gap
// crosses the limit: the switch fades over the next LAYER_MERGE_FADE times the limit
// (group_free_share), so no stair-stepped edge shows where the gap crosses it, as it did where a
// blurred sphere's fringe meets the floor's far edge behind it. A share s composites the group
// with alpha mix(its alpha, min(its alpha / transmittance, 1), s): at s = 1 the area a joining
// layer would have taken (opaque layers).
// A layer too faint to place (sum rho below EMPTY_COVERAGE: a few far kernel tails, such as a
// small bright point's bokeh) decides no grouping: its light joins the group open in front of
// it, or is composited alone.
// Colour and coverage come from the (sum rho c, sum rho) target, which may be float16; which
// layers are present and which group, and the mean depth, range and opacity, come from the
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

// The open group: its area-weighted light (sum area c), area, area-weighted opacity, and the
// float32 sums of its link layer (for its mean depth and range; w = 0: no group is open).
vec3 group_light = vec3(0.0);
float group_area = 0.0;
float group_opacity = 0.0;
vec4 link_dor = vec4(0.0);
float group_free_share = 0.0;

void add_to_group(vec4 color_weight, vec4 depth_opacity_range) {
    float weight = color_weight.a;
    float coverage = single_layer_resolve ? weight / OPAQUE_COVERAGE : weight;
    float area = clamp(coverage, 0.0, 1.0 - group_area);
    // A float16 sum can stay 0 where the float32 one is not (fragments below its smallest step).
    vec3 color = weight > 0.0 ? color_weight.rgb / weight : vec3(0.0);
    group_light += area * color;
    group_opacity += area * (depth_opacity_range.y / depth_opacity_range.w);
    group_area += area;
}

void composite_group() {
    if (group_area > 0.0) {
        float alpha = group_opacity;  // its area times its area-weighted opacity
        float free_alpha = transmittance > 0.0 ? min(alpha / transmittance, 1.0) : 1.0;
        alpha = mix(alpha, free_alpha, group_free_share);
        composited += transmittance * (alpha / group_area) * group_light;
        transmittance *= 1.0 - alpha;
    }
    group_light = vec3(0.0);
    group_area = 0.0;
    group_opacity = 0.0;
    link_dor = vec4(0.0);
    group_free_share = 0.0;
}

// How much of the area a joining layer would take a layer that fails the same-surface test at
// ``limits`` times its limit (> 1) starts its surface with, tested against ``link``.
float free_share(float limits, vec4 dor, vec4 link) {
    float link_range = link.z / link.w;
    float range_ratio = link_range > 0.0 ? (dor.z / dor.w) / link_range
                                         : MERGE_FADE_RANGE_RATIO_FULL;
    return (1.0 - smoothstep(1.0, 1.0 + LAYER_MERGE_FADE, limits))
        * smoothstep(MERGE_FADE_RANGE_RATIO_FROM, MERGE_FADE_RANGE_RATIO_FULL, range_ratio);
}

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    for (int i = 0; i < MAX_LAYERS; ++i) {
        if (i >= layer_count) break;
        vec4 cw = texelFetch(layer_color_weight[i], pixel, 0);
        vec4 dor = texelFetch(layer_depth_opacity_range[i], pixel, 0);
        if (dor.w <= 0.0) continue;
        bool open = link_dor.w > 0.0;
        if (dor.w < EMPTY_COVERAGE) {
            add_to_group(cw, dor);
            if (!open) composite_group();
            continue;
        }
        bool same_surface = false;
        float share = 0.0;
        if (open) {
            float gap = dor.x / dor.w - link_dor.x / link_dor.w;
            float limit = LAYER_MERGE_RANGES * (dor.z / dor.w + link_dor.z / link_dor.w);
            same_surface = gap <= limit;
            // the gap in limits: past the fade where the limit is 0
            float limits = limit > 0.0 ? gap / limit : 1.0 + LAYER_MERGE_FADE;
            if (!same_surface) share = free_share(limits, dor, link_dor);
        }
        if (!same_surface) {
            composite_group();
            group_free_share = share;
        }
        add_to_group(cw, dor);
        if (!same_surface || dor.w >= LAYER_LINK_COVERAGE * link_dor.w) link_dor = dor;
    }
    composite_group();
    out_image = vec4(composited + transmittance * background, 1.0 - transmittance);
}

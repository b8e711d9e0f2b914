// One depth slab composited under what lies in front of it (AlphaPass, blended "under" like the
// splats of alpha_composite.frag; NumPy twin: dofsplat.reference.alpha): its normalised colour
// sum w c / sum w with coverage a = min(sum w, ALPHA_MAX), and a times its mean depth. Right
// behind another slab (after_slab; its coverage p from previous_color), a seam: of a, the share
// beside that slab in the pinhole view (sum w t / sum w, alpha_slab_sums.frag) is added to p,
// the rest composited "over" it, in all at most ALPHA_MAX: coverage min(p + a_beside + (1 - p)
// a_behind, ALPHA_MAX). Why: a surface that crosses the cut is two slabs side by side, each
// covering part of the pixels along it, which "over" would give p + a - p a (streaks along a
// receding floor); the far side of a sphere lies behind its near side and stays "over". Its
// alpha under the blend (which multiplies by the 1 - p the previous slab left) is that
// coverage less p, over 1 - p.
uniform sampler2D slab_color;      // (sum w c, sum w)
uniform sampler2D slab_depth;      // (sum w z, sum w t, 0, 0)
uniform sampler2D previous_color;  // the previous slab's (sum w c, sum w)
uniform bool after_slab;           // the segment before this one is a slab

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 sums = texelFetch(slab_color, pixel, 0);
    if (sums.a <= 0.0) discard;
    vec2 depth_sums = texelFetch(slab_depth, pixel, 0).rg;
    float a = min(sums.a, ALPHA_MAX);
    float alpha = a;
    if (after_slab) {
        float p = min(texelFetch(previous_color, pixel, 0).a, ALPHA_MAX);
        float beside = a * clamp(depth_sums.g / sums.a, 0.0, 1.0);
        alpha = max(min(beside + (1.0 - p) * (a - beside), ALPHA_MAX - p), 0.0) / (1.0 - p);
    }
    out_color = vec4(alpha * sums.rgb / sums.a, alpha);
    out_depth = vec4(alpha * depth_sums.r / sums.a, 0.0, 0.0, alpha);
}

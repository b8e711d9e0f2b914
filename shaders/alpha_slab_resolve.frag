// One depth slab composited under what lies in front of it (AlphaPass, blended "under" like the
// splats of alpha_composite.frag; NumPy twin: dofsplat.reference.alpha): its normalised colour
// sum w c / sum w with coverage a = min(sum w, ALPHA_MAX), and a times its mean depth. Right
// behind another slab (after_slab; its coverage p from previous_color), a seam: the two are
// added where p + a <= 1 (one surface crossing the cut) and composited "over" where p + a >=
// 1 + ALPHA_SEAM_SLACK (one surface behind another), in between in proportion m: this slab's
// coverage is (1 - m p) a (at most ALPHA_MAX - p) where "over" gives (1 - p) a, so its alpha
// under the blend (which multiplies by the 1 - p the previous slab left) is that over 1 - p.
uniform sampler2D slab_color;      // (sum w c, sum w)
uniform sampler2D slab_depth;      // (sum w z, 0, 0, 0)
uniform sampler2D previous_color;  // the previous slab's (sum w c, sum w)
uniform bool after_slab;           // the segment before this one is a slab

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 sums = texelFetch(slab_color, pixel, 0);
    if (sums.a <= 0.0) discard;
    float a = min(sums.a, ALPHA_MAX);
    float alpha = a;
    if (after_slab) {
        float p = min(texelFetch(previous_color, pixel, 0).a, ALPHA_MAX);
        float m = clamp((p + a - 1.0) / ALPHA_SEAM_SLACK, 0.0, 1.0);
        alpha = max(min((1.0 - m * p) * a, ALPHA_MAX - p), 0.0) / (1.0 - p);
    }
    out_color = vec4(alpha * sums.rgb / sums.a, alpha);
    out_depth = vec4(alpha * texelFetch(slab_depth, pixel, 0).r / sums.a, 0.0, 0.0, alpha);
}

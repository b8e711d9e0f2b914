// One depth slab composited under what lies in front of it (AlphaPass, blended "under" like the
// splats of alpha_composite.frag; NumPy twin: dofsplat.reference.alpha): its normalised colour
// sum w c / sum w with coverage a = min(sum w, ALPHA_MAX), and a times its mean depth.
uniform sampler2D slab_color;  // (sum w c, sum w)
uniform sampler2D slab_depth;  // (sum w z, 0, 0, 0)

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    vec4 sums = texelFetch(slab_color, pixel, 0);
    if (sums.a <= 0.0) discard;
    float a = min(sums.a, ALPHA_MAX);
    out_color = vec4(a * sums.rgb / sums.a, a);
    out_depth = vec4(a * texelFetch(slab_depth, pixel, 0).r / sums.a, 0.0, 0.0, a);
}

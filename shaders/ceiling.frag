// bench ceiling: a constant per fragment, summed by additive blending (alpha counts fragments).
out vec4 frag_color;

void main() {
    frag_color = vec4(1.0);
}

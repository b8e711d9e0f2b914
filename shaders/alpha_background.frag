// The background under an alpha-composited image (AlphaPass: blended "under" with the opacity
// kept, rgb += (1 - A) background); the depth target gets nothing.
uniform vec3 background;

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;

void main() {
    out_color = vec4(background, 1.0);
    out_depth = vec4(0.0);
}

// The setup stage's per-splat outputs: splat.vert writes them (vs_splat, vs_quad), the setup
// pass captures both by transform feedback (setup_compact.geom: setup_splat, setup_quad) into
// the buffer that every layer pass draws from and that the read-back reads (Renderer.setup);
// splat_quad.vert hands a row's SplatFragmentInputs on to the fragments (fs_splat). Python's
// table of them is dofsplat.screen_splats.ScreenSplats, whose fields are these members in this
// order, each in the struct it names (tests/test_shaders.py holds the two equal).

// What every fragment of the splat reads (the tangent plane through splat_quad.vert's
// SplatPlaneInputs, common.glsl).
struct SplatFragmentInputs {
    vec2 center_px;            // GL window coordinates (y up)
    vec3 conic;                // V^-1 as (a, b, c)
    float amplitude;           // rho at the centre per unit profile
    vec3 color;                // shaded linear colour
    float opacity;
    float view_depth;          // centre view depth z
    float depth_range;         // same-surface depth range on the tangent plane (the layer peel's)
    float fringe_depth_range;  // its most extra where the fragment's depth is extrapolated
    float merge_range;         // the resolve's same-surface range
    vec3 eye_position;         // the centre and the tangent axes in eye space (SplatPlaneInputs)
    vec3 eye_axis_u;
    vec3 eye_axis_v;
    float disc_radius_sigmas;  // the CoC disc's radius in kernel sigmas (0: Gaussian)
    vec2 coc_weight_slope;     // the lens-shear weight slope (splat.vert), 1/px
};

// What only the setup pass and the quad (its bound) or only the read-back uses.
struct SplatQuadInputs {
    vec2 half_extent_px;       // conservative bound (disc + 3 sigmas)
    float visible;             // 1: draw the quad, 0: culled
    vec3 screen_covariance;    // the kernel's shape V as (Vxx, Vxy, Vyy)
    float coc_radius_px;
};

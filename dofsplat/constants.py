"""Numbers shared by the Python code, the NumPy reference and the GLSL shaders.

Each constant is defined here once. The shader loader passes the ``GLSL_DEFINES`` below to every
shader as ``#define``s, so GLSL never repeats a literal from this file.
"""

import math

from dofsplat.captures.sh import SH_C0, SH_C1, SH_C2, SH_C3, SH_COLOR_OFFSET
from dofsplat.colour import SRGB_DECODE_THRESHOLD, SRGB_GAMMA, SRGB_LINEAR_SLOPE, SRGB_OFFSET

# --- Reconstruction kernel -------------------------------------------------------------------
#: Standard deviation of a surfel's tangent-plane Gaussian per unit of its disc radius.
#: radius/sqrt(2) keeps the ripple of the kernel sum on jittered samples at a few percent
#: (radius/2 gave ~±15 %, DESIGN §3); tests/test_area_weights.py measures it.
SIGMA_PER_RADIUS = 1.0 / math.sqrt(2.0)
#: Kernels are truncated at this Mahalanobis radius (in standard deviations) ...
KERNEL_CUTOFF_SIGMA = 3.0
#: ... and renormalised by the mass inside it, so every truncated kernel still integrates to 1.
KERNEL_TRUNCATED_MASS = 1.0 - math.exp(-0.5 * KERNEL_CUTOFF_SIGMA**2)

# --- CoC kernel (render.kernel; dofsplat.disc_profile) -------------------------------------
#: The CoC blur kernels: "disc" convolves each splat's EWA Gaussian with the lens's uniform disc
#: of radius R (its own point spread); "gaussian" adds the disc's variance (kappa R)^2 instead.
#: The table is within 1.2 % of the exact profile's peak, its mass within 0.2 % of the
#: Gaussian's. An anisotropic footprint (its shape (V0 + R^2/4 I) / (1 + b^2/4), docs/design-
#: notes.md) elongated 3:1 to 11:1 misplaces 2-23 % of the energy where R is 1-32x the long axis,
#: at or below the variance-matched Gaussian's 2-46 % in every case measured (L1 against a
#: numerical convolution on a 0.1-0.25 px grid); a blurred point's energy inside R - 1 is within
#: 5 % of accum's, where the Gaussian puts 7 % too much there.
KERNELS = ("disc", "gaussian")
#: The disc kernel's radial profile is tabulated up to a CoC radius of this many kernel sigmas
#: (beyond, a closed form is within 0.1 % of it) ...
DISC_PROFILE_MAX_SIGMAS = 8.0
#: ... on a grid of this step in sigmas, along both the distance and the CoC radius (the
#: disc's edge is a sigma wide: bilinear lookups on this grid are within ~0.1 % of exact).
DISC_PROFILE_STEP = 1.0 / 16.0
#: Largest disc radius in kernel sigmas (a CoC of 10^4 sigmas has an edge 1e-4 of its radius:
#: already hard); keeps the kernel's shape finite when a footprint's sigma is ~0 (prefilter 0).
DISC_RADIUS_SIGMAS_LIMIT = 1e4
#: Largest CoC slope |grad R| (px per px) of the lens-shear weight (splat.vert): beyond it the
#: linearised lens shear folds over; a floor seen at grazing angles reaches ~1-2. The weight
#: itself (docs/design-notes.md): a floor alone at a 32 px CoC against accum 256 went from 28.3
#: to 41.4 dB (47.2 without LOD), its coverage from 1.32 to 1.00 +- 0.05; the default scene from
#: 28.3 to 32.5 dB.
COC_SLOPE_LIMIT = 4.0
#: Texture unit of the profile table in the accumulation pass (past the layer bounds').
DISC_PROFILE_UNIT = 8

# --- Screen space ----------------------------------------------------------------------------
#: Variance (px^2) of the screen-space anti-aliasing prefilter. Zwicker's 1 px^2 over-blurs
#: minified surfaces against a pixel-box reference; 0.3 px^2 scored ~7 dB better (DESIGN §3).
DEFAULT_PREFILTER_VARIANCE = 0.3
#: Largest half-extent of a splat's screen bound, in viewport sizes: larger-than-screen splats
#: are clipped to this, so a splat at the near plane never asks for a gigantic quad.
MAX_BOUND_VIEWPORTS = 1.0

# --- Same-surface depth range (DESIGN §3 "What a quick experiment taught") ------------------
#: Range = clamp(RANGE_TAN_FACTOR * radius * tan(theta), RANGE_MIN_RADII * radius,
#:               RANGE_MAX_RADII * radius) + RANGE_COC_FACTOR * (CoC radius in scene units).
#: The prototype used 6 CoC radii with a 10 %-of-depth layer merge; with the range-based merge
#: below, a large factor merges a blurred object with the floor behind it into one layer (blend
#: instead of occlusion). Against accum (128 samples) on the default scene at 200x150:
#: factor 6 -> 28.0 dB, 1 -> 31.0 dB, 2 -> 31.7 dB (with LAYER_MERGE_RANGES 0.5), 0 -> 22.0 dB.
#: Against an accum whose pinhole views resolve silhouettes (PINHOLE_LAYERS, no threshold) and
#: with the disc kernel (160x120, 256 samples, CoC 2 / 8 / 32 px): factor 2 -> 42.7 / 33.5 /
#: 27.7 dB, 1 -> 42.9 / 36.1 / 28.6 dB, 0.5 -> 42.9 / 36.0 / 27.2 dB: 2 merged a blurred sphere's
#: lower half with the floor behind it (the floor showed through it).
RANGE_TAN_FACTOR = 1.5
RANGE_MIN_RADII = 1.0
RANGE_MAX_RADII = 8.0
RANGE_COC_FACTOR = 1.0
#: The "radius" in the range above is the splat's extent: its disc radius plus this many
#: prefilter sigmas in scene units (fringe fragments then took the centre depth, which on a
#: tilted surface is off by the fringe's width times tan theta, so without it a sphere seen at
#: a distance split into see-through layers). Default scene, 200x150, vs accum 128:
#: 0 -> 32.2 dB, 1.5 -> 32.6 dB, 3 -> 32.1 dB; a 4-layer pinhole view vs the 1-layer one:
#: 28.7 dB -> 31.5 dB. Since fragment_depth_interval() (splat_fragment.glsl) a fragment on its
#: splat's tangent plane takes the plane's depth and the range of RANGE_DEVIATION_FACTOR below
#: (at least RANGE_MIN_RADII disc radii) plus the CoC term; the rest of this range only widens
#: fragments beyond the disc, by as much as their depth is uncertain there.
RANGE_FRINGE_SIGMAS = 1.5
#: A fragment on its splat's tangent plane has a range of this many plane deviations (the
#: splat record's ``deviation``, surfels.area.plane_deviation: how far its 16 nearest
#: neighbours lie off its plane or it off theirs; a LOD node's bounds its children's) over
#: cos theta, at least RANGE_MIN_RADII disc radii and at most the angle-widened extent above,
#: plus the CoC term. A flat model (deviation 0) keeps one disc radius, so the chessboard's table
#: stays hidden under its board; a noisy scan gets about the angle-widened extent, so its
#: neighbouring planes stay one surface. fast vs accum 64 at 200 px wide (igea / bunnies /
#: chameleon / milk_carton / chessboard / default), 0 (one disc radius everywhere) -> 36.1 /
#: 37.1 / 39.05 / 46.81 / 31.17 / 39.04 dB, 8 -> 41.71 / 40.16 / 40.70 / 47.86 / 31.42 / 39.20,
#: 16 -> 42.29 / 40.45 / 40.73 / 47.87 / 31.50 / 39.22, 32 -> 42.65 / 40.47 / 40.73 / 47.87 /
#: 31.50 / 39.21, the angle-widened extent wherever the deviation is not 0 -> 42.76 / 40.47
#: (before the tangent-plane range: 42.58 / 40.42). Against the ray-traced default scene and
#: chessboard, and the hidden table, every K is the same within 0.1 dB (their planes: 0).
#: The range needed is many times the 16-neighbour deviation: at a blurred pixel the splats
#: that meet lie further apart than 16 neighbours.
RANGE_DEVIATION_FACTOR = 32.0

# --- Layers and resolve ----------------------------------------------------------------------
#: Compile-time capacity of the layer loop (the resolve pass samples this many layer textures).
MAX_LAYERS = 8
#: Fragments within this many sigmas beyond a kernel's CoC disc bound a layer (visibility.frag);
#: the kernel's tail out to KERNEL_CUTOFF_SIGMA (weights below exp(-2) of the peak) is
#: accumulated but bounds nothing. With the whole 3-sigma tail bounding, the faint fringe of a
#: surface in front (weights ~1e-3) set the bound at an in-focus limb and pushed the surface
#: proper into the next layer with the backdrop, which drew a dark outline along silhouettes
#: (igea pinhole frame vs 4x4 supersampled: 40.5 dB, 43.3 at 1.5 sigmas, 42.7 at 2, its
#: silhouette band 28.5 -> 30.3 dB at 2; the default scene unchanged at 2, its band -0.1 dB at 1.5).
LAYER_BOUND_SIGMA = 2.0
#: Layers accumulated by one draw (two colour targets each; GL 4.3 guarantees 8 draw buffers).
LAYERS_PER_PASS = 4
#: Layers of a view of a scene with something transparent, all of them bounded.
DEFAULT_LAYER_CAP = 4
#: Layers of an opaque view without CoC blur (a pinhole frame, each lens sample of "accum"): a
#: silhouette's anti-aliasing fringe is a layer of partial coverage over the surface behind it.
#: One layer (the classic EWA resolve, render.layers = 1) has to take a pixel with coverage
#: >= OPAQUE_COVERAGE as opaque, which puts every silhouette ~0.8 px outside the true edge and
#: makes a sub-pixel feature up to 4x too bright (a blurred 4 mm patch: accum 0.80 of its light
#: against the fast method's 0.20 with one-layer lens views, 0.20 against 0.20 with two). The
#: second layer takes every fragment behind the first (dofsplat.pipeline.unbounded_last_layer); a
#: bounded second layer gave the same silhouette band (28.2 dB against a 4x4 supersampled
#: pinhole render) at 1.25x the time. Against fe7cb23's one layer: the fast method vs this
#: silhouette-true accum at a 2 px CoC on the default scene 32.9 -> 42.7 dB; the 400x300 default
#: pinhole frame 202-207 -> 283-300 ms (llvmpipe), its silhouette band 23.1 -> 28.2 dB and the
#: whole frame 31.7 -> 37.0 dB against the supersampled render.
PINHOLE_LAYERS = 2
#: Layers of an opaque view with CoC blur, the last one unbounded too: two bounded layers take
#: the blurred fringes in front, and what lies behind them is one surface in nearly every pixel.
#: Against four bounded layers (the default scene at 160x120 vs accum 256, llvmpipe, one run):
#: CoC 2 / 8 / 32 px 47.08 / 39.42 / 32.64 dB in 424 / 282 / 188 ms, three with the last
#: unbounded 47.32 / 39.38 / 32.62 dB in 317 / 231 / 124 ms (four with the last unbounded
#: 47.04 / 39.37 / 32.64 in 368 / 257 / 168 ms); the scans at 200x150, CoC 2 / 8 px: bunnies
#: 44.45 -> 44.51 / 39.36 -> 39.62, chameleon 43.85 / 39.19 unchanged, igea 43.71 -> 43.72 /
#: 42.11 -> 42.12 dB. The pinhole rule (two, the last unbounded) lost 1.2 and 3.3 dB on the
#: bunnies and the chameleon at 2 px (a noisy surface's pieces behind its first layer were
#: averaged with the backdrop) and 0.9 dB on the default scene at 32 px.
OPAQUE_BLURRED_LAYERS = 3
#: A layer's pixel whose kernel sum is below this is too faint to place: the resolve neither
#: merges nor separates surfaces by it (its mean depth and range come from a few far tails) but
#: still composites its light, into the surface open in front of it or alone; the postfilter
#: and view_depth() take it for background. Dropping such pixels, as the resolve once did, lost
#: 5.4 % of the light of a 4 mm patch blurred over a 10 px CoC (1.8e-4 of coverage a pixel;
#: fast 0.0530 against accum 0.0560), the bokeh of any small bright point.
EMPTY_COVERAGE = 1e-4
#: Clear value of a layer's visibility bound (view depth / depth_scale): no bound at the pixel.
EMPTY_DEPTH = 1.0
#: Largest bound a fragment writes (the float32 just below EMPTY_DEPTH): a far end beyond it,
#: from a huge same-surface range, still bounds its layer, so any epsilon merges surfaces
#: rather than leaving the layer empty.
LARGEST_BOUND = 1.0 - 2.0**-24
#: The peel mask (LayerPasses.visibility): a depth texture shared by the visibility passes, whose
#: value per pixel says how far peeling goes there. MASK_OPEN: later layers may still take
#: fragments. mask_finished_depth(i): layer i was the last to take a fragment's near end within
#: the bound's reach, so no visibility pass after it has work there: they draw their quads at
#: MASK_VISIBILITY_QUAD_DEPTH with depth test LESS, rejected before the fragment shader runs.
#: Values far apart: the depth texture is 24-bit fixed point.
MASK_OPEN = 1.0
MASK_VISIBILITY_QUAD_DEPTH = (MAX_LAYERS + 1.0) / (MAX_LAYERS + 2)
#: The peel mask's tiles (peel_tiles.frag): the greatest mask value over each square of this
#: many pixels, which splat_quad.vert tests a quad's bound against, so that a quad over finished
#: tiles only is not rasterised at all (rejecting its fragments one by one by the depth test
#: measured about a third of a full pass's time). A quad over more than MASK_TILES_PER_QUAD
#: tiles in a row or column is drawn untested (a few huge blurred splats: its loop would cost
#: more than it saves).
MASK_TILE_PX = 16
MASK_TILES_PER_QUAD = 8
#: Texture unit of the mask's tiles, read by splat_quad.vert (past the SH table's).
MASK_TILES_UNIT = 10


def mask_finished_depth(layer: int) -> float:
    """The peel mask's value where layer ``layer`` (0-based) is the last with work."""
    return (layer + 1.0) / (MAX_LAYERS + 2)

#: Single-layer resolve: coverage at and above which a pixel is fully opaque (the classic EWA
#: resolve); below it the surface colour is blended over the background in proportion, so the
#: silhouette against the empty background stays anti-aliased. 0.25 is about the coverage at the
#: edge of a silhouette's outermost discs, where the single layer's visibility bound ends.
OPAQUE_COVERAGE = 0.25
#: Two consecutive layers are one surface (the resolve groups them) when their mean depths differ
#: by less than this many times the sum of their mean same-surface ranges (a range-based rule
#: rather than a fraction of depth, so that a transparent sheet close in front of a wall is not
#: merged with it; 0.5 measured best of 0.5 / 1 / 1.5, see above). Inside a group the layers'
#: coverages are disjoint areas taken front to back (resolve.frag). That replaced a merge of the
#: summed sums wherever the coverages added up to at most 1.25 (and "over" above it), whose
#: switch showed as a stair-stepped line where a blurred sphere's fringe meets the floor. Against
#: accum at 200x150 (the scans: their own lenses; "default strong": 160x120, CoC 16 px): default
#: 40.02 -> 41.04, default strong 38.05 -> 39.09, chessboard 33.48 -> 33.56, bunnies 42.22 ->
#: 42.27 dB, the other scenes within 0.02 dB. With the areas, 0.35 instead of 0.5 gained
#: 0.2-0.4 dB on the scans but lost 0.3-0.4 on the default scene; 0.75 and 1 lost 0.4-1.4 dB
#: on the scans, the chessboard and default strong. Each layer is tested against its surface's
#: link layer (LAYER_LINK_COVERAGE), not the surface's coverage-weighted mean: a blurred floor
#: meeting a wall (tests/test_surfaces_whole.py), with LOD, had its nearer layers drag the mean
#: forward so that the wall joined the floor on one row and not the next, a line of 0.074 extra
#: step, now 0.021 (48.85 dB, was 46.55); the scenes moved by -0.02 to +0.01 dB (chessboard
#: 36.20 -> 36.18, default 40.92 -> 40.93, default strong 39.39 -> 39.40).
LAYER_MERGE_RANGES = 0.5
#: A layer that joins a surface becomes the surface's link, the layer the next one is tested
#: against, when its coverage is at least this share of the link's: the surface grows layer by
#: layer (a receding floor split over many layers stays one surface whatever their count), but
#: a faint piece between two surfaces cannot bridge them. With every joining layer a link, a
#: scan's stray fringe (coverage 0.02, between its face at 0.5 and a surface behind) chained
#: the two: igea at level 0 lost 0.5 dB (48.84 -> 48.31, the trade benchmark's view); with 0.25
#: 48.80 (0.5: 48.77, and the scenes within 0.01 dB of 0.25).
LAYER_LINK_COVERAGE = 0.25
#: A layer that fails the same-surface test starts a surface of its own, but where it is much
#: more blurred than the link it was tested against (its mean merge range at least
#: MERGE_FADE_RANGE_RATIO_FROM times the link's, in full from MERGE_FADE_RANGE_RATIO_FULL) the
#: switch from a joining layer's area (min(coverage, the free area)) to "over" fades over the
#: next LAYER_MERGE_FADE times the limit (resolve.frag's free_share): a hard switch drew a
#: stair-stepped edge where the default scene's blurred blue sphere's fringe meets the floor's
#: far edge behind it (its patch 4.3 levels of 255 RMS from accum 128 at 400x300, 2.9 with the
#: fade). Against accum at 200x150 (as LAYER_MERGE_RANGES): default 40.93 -> 41.01, default
#: strong 39.40 -> 39.43, bunnies 43.85 -> 43.82, the other scenes within 0.01 dB. A fade of
#: 0.25 left the steps (3.6 levels), 1 took default strong to 38.99 dB; without the range
#: condition, the fade of 0.25 cost igea and the bunnies 0.2 dB (their fringes over surfaces of
#: about their own blur want "over").
LAYER_MERGE_FADE = 0.5
MERGE_FADE_RANGE_RATIO_FROM = 1.5
MERGE_FADE_RANGE_RATIO_FULL = 3.0

# --- Lens visibility of hidden surfaces (render.lens_visibility; shaders/lens_visibility.glsl) -
#: A blurred view of surfels weights each splat that its pinhole view hides behind a nearer surface
#: on the same side of the focus plane, blurred less than it (the default scene's floor behind
#: its box), by how much of the lens sees it: 1 - the mean pinhole coverage of what lies nearer,
#: over a disc of radius |rho_front - rho_splat| (signed CoC radii, px) around its centre. The
#: rays that would carry that light past the nearer surface's blurred fringe are the ones the
#: nearer surface stops; without the weight the layers composite it under the fringe. (Behind
#: a sharp nearer surface the weight is another one: LENS_VISIBILITY_BLURRED_RATIO. The
#: figures of the next three constants are the first one's alone.)
#: A splat is hidden where the pinhole front surface at its centre is nearer than its own depth
#: by more than this fraction of it (and the taps count what is nearer by as much).
HIDDEN_DEPTH_FRACTION = 0.05
#: Samples of that disc per hidden splat (a Fibonacci spiral, nearest pixel); 64 measured the
#: same. On every hidden splat instead (in focus or across the focus too): 29.48 dB at 32 px
#: (the default scene at 80x60 against accum 256; 30.91 without the weight, 32.42 with it).
LENS_VISIBILITY_TAPS = 32
#: The weight's share of the blocked light grows from 0 to 1 as that disc's radius grows to
#: this many px. Within a few px of the nearer surface's edge the hidden light falls under its
#: blurred fringe, whose coverage the layers' "over" already takes from it: the full weight
#: there counts that twice. Default scene, 160x120, against accum 256, CoC 2 / 4 / 8 / 16 / 32 /
#: 64 px: without the weight 47.32 / 43.14 / 39.38 / 36.32 / 32.62 / 30.87 dB; full weight
#: 43.54 / 41.40 / 38.77 / 36.80 / 33.84 / 32.08; this ramp over 2 / 4 / 8 px 47.04 / 47.28 /
#: 47.32 at 2 px, 33.87 / 33.89 / 33.85 at 32 px.
LENS_VISIBILITY_RAMP_PX = 4.0
#: The pinhole front layer is drawn from its own LOD cut, of the pinhole view with nodes down
#: to this footprint (sigma, px; DEFAULT_LOD_FOOTPRINT_PX). The blurred view's cut, whose
#: nodes are as wide as its blur allows (~8 px sigma at 32 px), smears the nearer surface's
#: edge: 33.89 / 32.09 dB at 32 / 64 px, where a cut down to 4 px (1186 nodes of the default
#: scene at 160x120) scored 34.03 / 32.24 and the full pinhole cut (92314) 34.04 / 32.27.
#: Small objects need a finer front: a 4 px node is as wide as a chessboard pawn's collar, and
#: the pawn's parts hidden just behind each other were weighted by a smeared front. Against
#: accum at 200x150 (default strong: 160x120, CoC 16 px), 4 / 3 / 2 / 1.5 / 1 / 0.5 px: the
#: chessboard 33.56 / 34.41 / 36.05 / 36.65 / 37.88 / 38.12 dB, the bunnies 42.27 / 42.87 /
#: 43.42 / 43.69 / 43.76 / 43.95, default strong 39.09 / 39.20 / 39.43 / 39.45 / 39.66 / 39.73,
#: milk carton 49.66 -> 50.00 at 2 px, igea 43.53 -> 43.78, the rest within 0.2 dB. The front
#: of default strong took 15 / 18 / 29 ms of a ~140 ms frame at 4 / 3 / 2 px (1186 / 2312 /
#: 6734 nodes; 1.5 px: 11811, 1 px: 1.3x the frame, 0.5 px: 2.2x): 2 px is where the accuracy
#: still pays for the time.
LENS_VISIBILITY_FOOTPRINT_PX = 2.0
#: That weight ("seen by the lens": 1 - the share of the lens the nearer surface blocks) is right
#: where the nearer surface is blurred too: its fringe, composited "over", covers little of
#: where the hidden light lands. Behind a sharp surface the light the lens blocks is what
#: would land on that surface, which "over" hides already; there the weight is the light let
#: past the surface over the light "over" lets past it ("past over": both from taps, the
#: pixels the light lands on read in the pinhole front). The weight blends from "past over" to
#: "seen by the lens" as |rho_front| / |rho_splat| grows to this ratio. Against accum 256:
#: "seen by the lens" alone, the default scene (160x120, CoC 2 / 4 / 8 / 16 / 32 / 64 px)
#: 47.28 / 43.20 / 39.47 / 36.66 / 34.03 / 32.24 dB, but igea and the bunnies with their own
#: lenses (200x150) 41.86 and 40.78 dB, 42.64 and 41.21 without any weight (a sharp head before
#: a blurred backdrop); "past over" alone 44.13 / 42.22 / 39.39 / 36.75 / 33.39 / 31.71, igea
#: 42.52; this blend 47.28 / 43.20 / 39.50 / 36.72 / 34.00 / 32.24, igea 42.61, bunnies 41.20
#: (a ratio of 0.3: 34.03 at 32 px, igea 42.49; 1: 33.77 at 32 px, igea 42.66).
LENS_VISIBILITY_BLURRED_RATIO = 0.5
#: A splat hidden just behind the front (farther than the front's mean same-surface merge
#: range at its centre, nearer than that plus this many of its own CoC radii in scene units,
#: |rho_s| z / eta) is one that the blurred view's layers take into the front's layer, where no
#: "over" hides it: a box's bottom face and the board under it, 0.1 behind its top face at a
#: 5 px CoC (the chessboard's plinths, a bright streaked slab without it). Its weight is then
#: "seen by the lens" in full, without the ramp, whichever surface is blurred more. With the
#: front of bounding fragments only (LensVisibilityPass, its kernels' tails dropped), against
#: accum 256 (the default scene 160x120, CoC 2 / 4 / 8 / 16 / 32 / 64 px; the scenes' own lenses
#: at 200 px wide: the chessboard without its glass queen, bunnies, chameleon, igea,
#: milk_carton; default): 0 (no such branch) 47.31 / 43.22 / 39.56 / 36.75 / 33.82 / 32.06 dB;
#: 29.88, 41.24, 40.90, 42.64, 47.97, 39.45; 2 -> 47.34 / 43.37 / 39.93 / 37.35 / 34.09 /
#: 32.04; 31.20, 41.47, 41.13, 42.65, 47.67, 39.66; 4 -> 47.38 / 43.45 / 40.02 / 37.36 / 34.52
#: / 32.83; 31.23, 42.03, 41.15, 42.55, 47.67, 39.92; 8 -> 47.33 / 43.26 / 39.70 / 36.75 /
#: 34.50 / 32.87; 31.23, 42.04, 41.27, 42.49, 47.67, 39.72. Without the front's tails dropped
#: the leakage scene fell from 55.1 to 31.0 dB: at a sharp card's edge the front's mean depth
#: was a blend of card and wall, which put the wall's splats just behind "the front".
#: What it left with the front's 4 px nodes (ef1ce10, the scenes at 200 px wide against accum
#: 256): the chessboard's table, 0.06 below the board, lies 0.11 behind it in view depth at the
#: near ranks, about the front's merge range there (0.11: 4 px nodes at a grazing angle), so
#: most table splats passed as the front itself (weight 1) and made up to 17 % of the board's
#: layers near the image's bottom (1.8 % over its lower third; accum: none). The front's merge
#: range halved (or quartered) for this test lost 1.1 (0.5) dB on the chessboard, 0.1 (0.6) on
#: the default scene; the front's coverage read as opaque from 0.5 (its level inside a surface
#: scattered 0.57-1.67 over the 4 px nodes) gained 0.35 dB on the chessboard and lost 0.14-0.29
#: on bunnies, igea and the milk carton. Neither was kept. The 2 px front
#: (LENS_VISIBILITY_FOOTPRINT_PX) has a merge range of 0.05 there, and the same table splats
#: now weigh 0.12-0.36 on average (three sample pixels near the bottom).
SAME_LAYER_COC_EXTENTS = 4.0
#: The golden angle (radians) between consecutive taps of the spiral.
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
#: Texture units of the pinhole front layer's (sum rho c, sum rho) and depth sums in the
#: accumulation pass that applies the weight (past the alpha slabs').
LENS_VISIBILITY_COVERAGE_UNIT = 13
LENS_VISIBILITY_DEPTH_UNIT = 14

# --- Alpha compositing (render.compositing = "alpha": captures) -------------------------
#: Largest opacity of one fragment (3D Gaussian Splatting's cap): the front-to-back product of
#: (1 - alpha) never reaches 0, as in the captures' own rasteriser.
ALPHA_MAX = 0.99
#: Width in texels of the RGB32F table of a capture's spherical-harmonic coefficients (record i's
#: coefficient k is texel i * K + k, row-major): 4096 x 4096 texels hold 10^6 splats at degree 3
#: within llvmpipe's 16384-texel side.
SH_TABLE_WIDTH = 4096
#: Texture unit of that table in every splat program (past the profile table's).
SH_TABLE_UNIT = 9
#: Blurred alpha views composite depth slabs (dofsplat.pipeline.alpha_slabs): a slab is at
#: most ALPHA_SLAB_COCS CoC radii deep in scene units at its depth. Each is composited as its
#: own pinhole image (its splats unblurred, "over" in order) spread by each pixel's CoC disc
#: (alpha_slab_gather.frag, on a pyramid), and the slabs composited "over". Measured against
#: accum 128 on the three sample captures at 200x150 (largest CoC ~6 px), PSNR 3DGS / 2DGS /
#: .splat: 8 CoCs 37.4 / 39.7 / 37.4 dB, 16: 40.3 / 40.7 / 39.5, 32: 41.6 / 41.4 / 43.5,
#: 64: 43.6 / 43.9 / 46.3, one slab a side of the focus plane 43.6 / 43.9 / 46.6 (every cut
#: through a surface is a seam; postfilter 35.8 / 39.2 / 38.9). The gap rule below keeps
#: surfaces apart.
ALPHA_SLAB_COCS = 64.0
#: ... and a slab ends where the sorted centre depths jump by more than this many CoC radii:
#: a gathered slab cannot show what its nearer surface hides of its farther one from the lens
#: centre, slabs composited "over" can. scenes/partial_occlusion.toml as flat-Gaussian
#: captures at 160x120 focused at 0.5 (card and wall both behind the focus plane): 43.1 dB with
#: the gap cut (1 or 2 CoCs), 27.7 without at 16 CoCs and deeper (postfilter 36.4); focused at
#: 8 (both in front): 35.8 against 25.5 for one slab a side (postfilter 28.0). The captures'
#: figures above are the same with and without it.
ALPHA_SLAB_GAP_COCS = 1.0
#: ... splats whose CoC radius is below this many typical unblurred footprint sigmas of the
#: view (dofsplat.pipeline.typical_footprint_px) are composited one by one, exactly as in the
#: pinhole view, CoC-widened: around the focus plane, where a slab's CoC-radius depth would
#: be a sliver. 0.5 against 1.5 (chosen for the slabs of summed splats before the gather):
#: 3DGS sample at 200x150, 8-CoC slabs, 37.4 against 33.9 dB (1.0: 35.5, 0.25: 37.3); at 1.5 a
#: slightly blurred sphere stayed "sharp", its veils' rim too steep.
ALPHA_SHARP_FOOTPRINTS = 0.5

# --- Level of detail -------------------------------------------------------------------------
#: A coarse node is drawn where its projected LOD blur variance is at most this fraction of the
#: view's blur variance (sigma_dof^2 + prefilter). 0.25 (LOD sigma <= half the DOF sigma) cost
#: at most 1.7 dB in the prototype where the whole variance (1.0) cost 4-7 dB (DESIGN §3).
DEFAULT_LOD_BIAS = 0.25
#: ... times LOD_COLOR_TOLERANCE over the node's colour contrast where that is larger (linear
#: RGB; the contrast between its children, times the cosine of the viewing angle:
#: lod._color_allowance). An extra blur's colour error grows with the contrast it blurs. 0.03
#: at 200x150 against accum 256: partial occlusion 42.3 -> 51.2 dB for 1.6 % more splats,
#: default 39.92 -> 40.02 for 2.7 % more, igea 42.55 -> 43.50, chameleon 41.96 -> 42.11, milk
#: carton 49.15 -> 48.87 (its scan's edge, where the coverage was 1.1, drawn finer); 0.01:
#: 53.7 dB, the default 8.7 % more splats. Without the cosine 0.03 drew the default's receding
#: checker floor at 24 % more splats (and 0.1 / 0.05 gave partial occlusion 44.3 / 48.0 dB).
LOD_COLOR_TOLERANCE = 0.03
#: Disc kernel: a coarse node's tangent variance is at least this times its LOD variance along
#: each axis (splat.vert's node_overlap_variance), and ``select_nodes`` counts its LOD blur this
#: many times. Why: a node's moment-matched Gaussian has sigma ~ 0.29 L at its cell size L, and
#: such Gaussians do not add up to a constant on their lattice; the Gaussian kernel's DOF blur
#: smooths that away (sigma >= 0.58 L), the disc's sharp edge passes it (its transform
#: 2 J1(x) / x at x = 2 pi R / L). A blurred wall of coarse nodes read coverage 0.958 .. 1.036 in
#: a grid of dots (level 0: 1.000 .. 1.001), its alpha down to 0.958 over a black background
#: (tests/test_surfaces_whole.py, the floor and the wall). At 1.45 (sigma >= 0.35 L), the
#: selection counting it: alpha >= 0.998, for 17 % more splats at 8-64 px CoC (default scene,
#: 320x240; 4.5 % at 2 px); against accum 256 at 200x150 partial occlusion +4.1 dB, milk carton
#: +0.5, bunnies +0.4, leakage +0.2, chessboard and igea +0.1, the default scene and default
#: strong -0.0, foreground/background -0.1, chameleon -0.2. The widening alone (the same cut)
#: left alpha 0.985 and cost up to 1.2 dB; the finer cut alone left the ripple wherever R / L
#: falls on a peak of the disc's transform. 1.6 read the same but put one dark speck on the
#: floor under default strong's red sphere (a layer pair passing the merge test by 1 %).
LOD_NODE_OVERLAP = 1.45
#: ... or where its footprint (the long axis's sigma, px) is at most this, blurred or not: below a
#: pixel the children's detail is gone in the prefilter and the pixel grid anyway. 0.5 px drew a
#: sharp 256x192 view of the default layout at 2.1M surfels with 518k splats instead of 783k for
#: 0.38 dB against the 4x4 supersampled image; 0.35 px: 730k, 0.04 dB; 0.7 px: 319k, 1.2 dB.
DEFAULT_LOD_FOOTPRINT_PX = 0.5

# --- Shading -------------------------------------------------------------------------------
#: Lights a scene may have (uniform array size in splat.vert).
MAX_LIGHTS = 8

# --- Lens ------------------------------------------------------------------------------------
#: Per-axis standard deviation of the Gaussian standing for the uniform CoC disc, per unit CoC
#: radius (the variance of a uniform disc of radius R is R^2/4).
DEFAULT_KAPPA = 0.5
#: Default number of lens samples of method "accum".
DEFAULT_ACCUM_SAMPLES = 64

# --- Postfilter (method "postfilter": the image-space baseline, DESIGN §5) -------------------
#: Largest CoC radius (px) the postfilter gathers over. Its cost grows with the square of the
#: gather radius, so a huge aperture is clamped here (finite time, a bounded 129 x 129 window);
#: 64 px is beyond the blur a game engine lets a postfilter reach at these resolutions.
POSTFILTER_MAX_RADIUS_PX = 64.0
#: Smallest one: a CoC disc is at least the pixel itself. With the disc's soft 1-px edge (full
#: weight inside R - 0.5, none beyond R + 0.5) a 0.5 px disc covers exactly its own pixel, so an
#: in-focus pixel (and a pinhole lens) passes through the gather unchanged.
POSTFILTER_MIN_RADIUS_PX = 0.5
#: Radius step (px) of the table of a soft CoC disc's lattice area (dofsplat.disc_gather): 1/64
#: px keeps the linear interpolation within 0.5 % of the exact sum (where a kink of the sum at
#: a small radius falls between two entries), 0.07 % above 3 px (4065 float32 texels).
DISC_AREA_STEP = 1.0 / 64.0
#: A blurred alpha view's depth slab is gathered on a pyramid of its pinhole image (2 x 2 sums
#: per level; dofsplat.disc_gather.level_up_share): a pixel of CoC radius R spreads from the
#: level where its disc is between ALPHA_SLAB_LEVEL_RADIUS_PX and twice that in texels (level 0
#: below twice that), so a gather never reaches past 2 ALPHA_SLAB_LEVEL_RADIUS_PX + 1/2 texels
#: and its cost no longer grows with the square of the blur (the image-space twin of the LOD
#: hierarchy); the coarse levels' sums are interpolated bilinearly to the pixels. Against one
#: level, PSNR vs accum 128 of the NumPy twin at 200x150, 3DGS sample at a largest CoC of 8 and
#: 32 px and .splat at 32 px: 3 px -0.62 / -0.09 / -0.22 dB, 4 px -0.34 / -0.12 / -0.04, 6 px
#: 0.00 / +0.05 / -0.01, 8 px 0.00 / -0.02 / -0.01. The 3DGS sample's blurred frame at 400x300
#: (largest CoC 23 px), llvmpipe, 2 cores: 1233 ms on one level, 253 ms at 6 px (tools/
#: ab_frames.py; 4 px and 3 px some 30 % faster still, the gather of level 0 the bulk of it;
#: measured before ALPHA_SLAB_REACH_TILE, which took the frame to 177 ms).
ALPHA_SLAB_LEVEL_RADIUS_PX = 6.0
#: ... and a pixel moves up to the next level over the last ALPHA_SLAB_LEVEL_BLEND octave of
#: its level's radii (a linear share), so that no edge shows where the radius crosses a level.
ALPHA_SLAB_LEVEL_BLEND = 0.25

#: A slab level's gather reaches, at each texel, only as far as the widest disc of the
#: ALPHA_SLAB_REACH_TILE x ALPHA_SLAB_REACH_TILE tiles of sources around it
#: (alpha_slab_reach.frag): near the focus plane most of a slab's discs are far smaller than
#: its largest. The image is the same (a disc reaches no further than its radius). Blurred
#: frames at 400x300 (tools/ab_frames.py, one run): 3DGS / .splat samples 140 / 149 ms at 8,
#: 153 / 148 at 4, 158 / 167 at 16; 398 / 270 without the tiles (and the slab boxes).
ALPHA_SLAB_REACH_TILE = 8

GLSL_DEFINES: dict[str, float | int] = {
    "KERNEL_CUTOFF_SIGMA": KERNEL_CUTOFF_SIGMA,
    "KERNEL_TRUNCATED_MASS": KERNEL_TRUNCATED_MASS,
    "MAX_BOUND_VIEWPORTS": MAX_BOUND_VIEWPORTS,
    "DISC_PROFILE_MAX_SIGMAS": DISC_PROFILE_MAX_SIGMAS,
    "DISC_PROFILE_STEP": DISC_PROFILE_STEP,
    "DISC_RADIUS_SIGMAS_LIMIT": DISC_RADIUS_SIGMAS_LIMIT,
    "LOD_NODE_OVERLAP": LOD_NODE_OVERLAP,
    "COC_SLOPE_LIMIT": COC_SLOPE_LIMIT,
    "SIGMA_PER_RADIUS": SIGMA_PER_RADIUS,
    "RANGE_TAN_FACTOR": RANGE_TAN_FACTOR,
    "RANGE_MIN_RADII": RANGE_MIN_RADII,
    "RANGE_MAX_RADII": RANGE_MAX_RADII,
    "RANGE_COC_FACTOR": RANGE_COC_FACTOR,
    "RANGE_DEVIATION_FACTOR": RANGE_DEVIATION_FACTOR,
    "RANGE_FRINGE_SIGMAS": RANGE_FRINGE_SIGMAS,
    "MAX_LAYERS": MAX_LAYERS,
    "LAYER_BOUND_SIGMA": LAYER_BOUND_SIGMA,
    "EMPTY_COVERAGE": EMPTY_COVERAGE,
    "LARGEST_BOUND": LARGEST_BOUND,
    "EMPTY_DEPTH": EMPTY_DEPTH,
    "MASK_OPEN": MASK_OPEN,
    "MASK_VISIBILITY_QUAD_DEPTH": MASK_VISIBILITY_QUAD_DEPTH,
    "MASK_TILE_PX": MASK_TILE_PX,
    "MASK_TILES_PER_QUAD": MASK_TILES_PER_QUAD,
    "OPAQUE_COVERAGE": OPAQUE_COVERAGE,
    "LAYER_MERGE_RANGES": LAYER_MERGE_RANGES,
    "LAYER_LINK_COVERAGE": LAYER_LINK_COVERAGE,
    "LAYER_MERGE_FADE": LAYER_MERGE_FADE,
    "MERGE_FADE_RANGE_RATIO_FROM": MERGE_FADE_RANGE_RATIO_FROM,
    "MERGE_FADE_RANGE_RATIO_FULL": MERGE_FADE_RANGE_RATIO_FULL,
    "MAX_LIGHTS": MAX_LIGHTS,
    "HIDDEN_DEPTH_FRACTION": HIDDEN_DEPTH_FRACTION,
    "LENS_VISIBILITY_TAPS": LENS_VISIBILITY_TAPS,
    "SAME_LAYER_COC_EXTENTS": SAME_LAYER_COC_EXTENTS,
    "LENS_VISIBILITY_RAMP_PX": LENS_VISIBILITY_RAMP_PX,
    "LENS_VISIBILITY_BLURRED_RATIO": LENS_VISIBILITY_BLURRED_RATIO,
    "GOLDEN_ANGLE": GOLDEN_ANGLE,
    "ALPHA_MAX": ALPHA_MAX,
    "SH_TABLE_WIDTH": SH_TABLE_WIDTH,
    "POSTFILTER_MAX_RADIUS_PX": POSTFILTER_MAX_RADIUS_PX,
    "POSTFILTER_MIN_RADIUS_PX": POSTFILTER_MIN_RADIUS_PX,
    "DISC_AREA_STEP": DISC_AREA_STEP,
    "ALPHA_SLAB_LEVEL_RADIUS_PX": ALPHA_SLAB_LEVEL_RADIUS_PX,
    "ALPHA_SLAB_LEVEL_BLEND": ALPHA_SLAB_LEVEL_BLEND,
    "ALPHA_SLAB_REACH_TILE": ALPHA_SLAB_REACH_TILE,
}
# The spherical-harmonic basis of captures (dofsplat.captures.sh) and the sRGB decode
# (dofsplat.colour), defined there: splat.vert evaluates capture colours with them.
GLSL_DEFINES.update({
    "SH_C0": SH_C0, "SH_C1": SH_C1, "SH_COLOR_OFFSET": SH_COLOR_OFFSET,
    **{f"SH_C2_{i}": c for i, c in enumerate(SH_C2)},
    **{f"SH_C3_{i}": c for i, c in enumerate(SH_C3)},
    "SRGB_DECODE_THRESHOLD": SRGB_DECODE_THRESHOLD, "SRGB_LINEAR_SLOPE": SRGB_LINEAR_SLOPE,
    "SRGB_OFFSET": SRGB_OFFSET, "SRGB_GAMMA": SRGB_GAMMA,
})

"""Model import (dofsplat.io): meshes through trimesh, PCD through pypcd4, `dofsplat convert`,
model files in scenes, the curated scenes in scenes/, and the real models in ../shared/models
(skipped, with the reason, where that folder is absent)."""

import tomllib
from pathlib import Path

import numpy as np
import pypcd4
import pytest
import trimesh
from conftest import MODELS, REPO, make_scene
from PIL import Image
from plyfile import PlyData, PlyElement

from dofsplat.cli import main
from dofsplat.colour import srgb_to_linear
from dofsplat.errors import DofsplatError
from dofsplat.io import model_kind, read_model
from dofsplat.io.mesh_files import decode_tristrips, load_mesh_geometry
from dofsplat.scene.config import load_scene, scene_from_dict
from dofsplat.surfels.ply import read_surfel_ply

# --- helpers ---------------------------------------------------------------------------------

QUAD_V = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
QUAD_VT = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"


def _one_line_error(call, *needles):
    with pytest.raises(DofsplatError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    for needle in needles:
        assert needle in text, text
    return text


def _textured_quad(tmp_path: Path, negative: bool = True) -> Path:
    """A 2 x 2 quad in the z = 0 plane (normal +z) with UVs over the whole texture; the texture
    has four quadrants: red (top left), green (top right), blue (bottom left), sRGB 128 grey
    (bottom right). Faces use negative (relative) indices when ``negative``."""
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:32, :32] = (255, 0, 0)
    tex[:32, 32:] = (0, 255, 0)
    tex[32:, :32] = (0, 0, 255)
    tex[32:, 32:] = (128, 128, 128)
    Image.fromarray(tex).save(tmp_path / "quad.png")
    (tmp_path / "quad.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd quad.png\n")
    faces = ("f -4/-4 -3/-3 -2/-2\nf -4/-4 -2/-2 -1/-1\n" if negative
             else "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    path = tmp_path / ("quad_neg.obj" if negative else "quad.obj")
    path.write_text(f"mtllib quad.mtl\n{QUAD_V}{QUAD_VT}usemtl m\n{faces}")
    return path


def _write_ply(path: Path, vertices: np.ndarray, faces=None, strips=None, colors=None) -> Path:
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    v = np.empty(len(vertices), fields)
    for i, a in enumerate("xyz"):
        v[a] = vertices[:, i]
    if colors is not None:
        for i, c in enumerate(("red", "green", "blue")):
            v[c] = colors[:, i]
    elements = [PlyElement.describe(v, "vertex")]
    for name, lists in (("face", faces), ("tristrips", strips)):
        if lists is not None:
            e = np.empty(len(lists), [("vertex_indices", object)])
            for i, item in enumerate(lists):
                e["vertex_indices"][i] = np.asarray(item, np.int32)
            elements.append(PlyElement.describe(e, name, val_types={"vertex_indices": "i4"}))
    PlyData(elements, byte_order="<").write(str(path))
    return path


def _write_pcd(path: Path, columns: dict, encoding: str = "binary_compressed",
               width: int | None = None, height: int = 1,
               viewpoint=(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)) -> Path:
    names = tuple(columns)
    arrays = [np.asarray(c) for c in columns.values()]
    cloud = pypcd4.PointCloud.from_points(arrays, names, tuple(a.dtype for a in arrays))
    meta = cloud.metadata.model_copy(update={"width": width or len(arrays[0]),
                                             "height": height, "viewpoint": viewpoint})
    pypcd4.PointCloud(meta, cloud.pc_data).save(path, encoding=pypcd4.Encoding(encoding))
    return path


def _packed_rgba(rgb: np.ndarray, alpha: int = 255) -> np.ndarray:
    rgb = rgb.astype(np.uint32)
    return (np.uint32(alpha) << 24) | (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]


def _organised_plane(w: int = 24, h: int = 18, z: float = 1.0):
    """An organised w x h cloud of a plane at depth z, one NaN row and column (no depth)."""
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    x = ((u - w / 2) * 0.01).astype(np.float32)
    y = ((v - h / 2) * 0.01).astype(np.float32)
    zz = np.full(x.shape, z, np.float32)
    for a in (x, y, zz):
        a[3, :] = np.nan  # a row without measurements
        a[:, 5] = np.nan
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = 200
    rgb[..., 2] = (u * 10 % 256).astype(np.uint8)
    return x.ravel(), y.ravel(), zz.ravel(), rgb.reshape(-1, 3)


# --- meshes ----------------------------------------------------------------------------------


def test_obj_texture_colours_follow_the_uvs(tmp_path):
    s = read_model(_textured_quad(tmp_path), samples=3000)
    assert 2000 < len(s) <= 3000
    np.testing.assert_allclose(s.position[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(s.normal, np.tile([0, 0, 1], (len(s), 1)), atol=1e-6)
    x, y = s.position[:, 0], s.position[:, 1]
    inner = (np.abs(x) > 0.1) & (np.abs(y) > 0.1)  # away from the bilinear seams
    expect = {(-1, 1): (1, 0, 0), (1, 1): (0, 1, 0), (-1, -1): (0, 0, 1),
              (1, -1): (srgb_to_linear(128 / 255.0),) * 3}
    for (sx, sy), rgb in expect.items():
        quadrant = inner & (np.sign(x) == sx) & (np.sign(y) == sy)
        assert quadrant.sum() > 200
        np.testing.assert_allclose(s.color[quadrant], np.tile(rgb, (quadrant.sum(), 1)),
                                   atol=1e-4)
    np.testing.assert_array_equal(s.alpha, 1.0)
    # Partition of unity: the area weights add up to the quad's area.
    assert s.area.sum() == pytest.approx(4.0, rel=0.08)


def test_obj_negative_indices_equal_positive_ones(tmp_path):
    a = read_model(_textured_quad(tmp_path, negative=True), samples=500, seed=3)
    b = read_model(_textured_quad(tmp_path, negative=False), samples=500, seed=3)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.color, b.color)


def _tetra():
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], np.float32)
    faces = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]  # outward (counter-clockwise)
    return v, faces


@pytest.mark.parametrize("inverted", [False, True])
def test_ply_faces_vertex_colours_and_outward_normals(tmp_path, inverted):
    v, faces = _tetra()
    if inverted:  # wound inside out: the importer turns it right
        faces = [f[::-1] for f in faces]
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]], np.uint8)
    path = _write_ply(tmp_path / "tetra.ply", v, faces=faces, colors=colors)
    assert model_kind(path) == "mesh"
    s = read_model(path, samples=2000)
    outward = np.einsum("ij,ij->i", s.normal, s.position) > 0
    assert outward.all()
    # Vertex colours interpolate in linear light: near the red corner, red dominates.
    near_red = np.linalg.norm(s.position - v[0], axis=1) < 0.3
    assert near_red.sum() > 5
    assert np.all(s.color[near_red, 0] > 0.6)
    assert np.all(s.color[near_red, 1:] < 0.25)


def test_mesh_faces_of_zero_area_are_dropped(tmp_path):
    """A degenerate (zero-area) face has no normal: it is dropped before sampling, and the
    samples lie on the other faces with their normals."""
    v, faces = _tetra()
    v = np.vstack([v, [[3, 3, 3]]]).astype(np.float32)
    path = tmp_path / "degenerate.obj"
    trimesh.Trimesh(v, [*faces, [0, 4, 0]], process=False).export(path)
    surfels = read_model(path, samples=400, seed=1)
    assert len(surfels) > 100 and np.all(np.isfinite(surfels.normal))
    assert np.abs(surfels.position).max() <= 1.0 + 1e-6  # nothing on the sliver out to (3, 3, 3)


def test_tristrip_decoding_keeps_the_winding_and_drops_degenerates():
    strips = [np.array([0, 1, 2, 3, -1, 4, 5, 6, 6, 7])]
    tri = decode_tristrips(Path("x.ply"), strips, 8)
    # (0 1 2), (2 1 3) [odd: first two swapped], restart, (4 5 6); (5 6 6), (6 6 7) degenerate.
    np.testing.assert_array_equal(tri, [[0, 1, 2], [2, 1, 3], [4, 5, 6]])


def test_ply_tristrips_mesh(tmp_path):
    """A 3 x 2 grid of quads as two strips (one list per row, and a -1 restart inside):
    trimesh reads no faces from it, so the strips are decoded, with one winding (+z)."""
    g = np.stack(np.meshgrid(np.arange(4.0), np.arange(3.0)), -1).reshape(-1, 2)
    v = np.column_stack([g, np.zeros(len(g))]).astype(np.float32)

    def row(r):  # vertices of rows r+1 and r, zigzag; the first triangle is counter-clockwise
        return [i for c in range(4) for i in ((r + 1) * 4 + c, r * 4 + c)]

    path = _write_ply(tmp_path / "strips.ply", v, strips=[[*row(0), -1, *row(1)]])
    geometry = load_mesh_geometry(path)
    assert len(geometry) == 1 and len(geometry[0].faces) == 12
    assert geometry[0].area == pytest.approx(6.0)
    s = read_model(path, samples=1500)
    np.testing.assert_allclose(s.normal[:, 2], 1.0, atol=1e-6)
    # The weights sum to about the area (a little more: the rim's discs reach past the edge).
    assert s.area.sum() == pytest.approx(6.0, rel=0.15)


def test_stl_box_and_vertex_sampling(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(1.0, 2.0, 0.5)).export(path)
    s = read_model(path, samples=4000)
    outward = np.einsum("ij,ij->i", s.normal, s.position) > 0
    assert outward.all()
    on_face = np.isclose(np.abs(s.position), [0.5, 1.0, 0.25], atol=1e-6).any(axis=1)
    assert on_face.all()
    # Flat faces keep flat discs: every normal is a face's axis.
    assert np.allclose(np.abs(s.normal).max(axis=1), 1.0, atol=1e-6)
    assert s.area.sum() == pytest.approx(2 * (2 + 0.5 + 1), rel=0.1)
    corners = read_model(path, sampling="vertices")
    assert len(corners) == 8  # the STL's triangle soup merged by position


def test_scene_model_file_takes_mesh_keys(tmp_path):
    obj = _textured_quad(tmp_path)
    scene = make_scene({"model": [{"file": obj.name, "mesh_samples": 700},
                                  {"file": obj.name, "mesh_sampling": "vertices"}]}, tmp_path)
    assert 500 < len(scene.models[0].surfels) <= 700
    assert len(scene.models[1].surfels) == 4
    _one_line_error(lambda: make_scene({"model": [{"shape": "plane", "mesh_samples": 5}]}),
                    "model[0].mesh_samples", "only valid with a mesh 'file'")


# --- point clouds ----------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_encodings_organised_nan_dropped_rgba_and_viewpoint(tmp_path, encoding):
    x, y, z, rgb = _organised_plane()
    path = _write_pcd(tmp_path / f"c_{encoding}.pcd",
                      {"x": x, "y": y, "z": z, "rgba": _packed_rgba(rgb, alpha=0)},
                      encoding, width=24, height=18, viewpoint=(0, 0, 5, 1, 0, 0, 0))
    s = read_model(path)
    valid = ~np.isnan(x)
    assert len(s) == valid.sum() == (24 - 1) * (18 - 1)
    np.testing.assert_allclose(s.position, np.column_stack([x, y, z])[valid], atol=1e-6)
    # Packed colours, sRGB-decoded; the alpha byte (0 here) is ignored.
    np.testing.assert_allclose(s.color, srgb_to_linear(rgb[valid] / 255.0), atol=1e-6)
    np.testing.assert_array_equal(s.alpha, 1.0)
    # Normals estimated and turned towards the VIEWPOINT (z = 5, in front of the plane).
    assert np.all(s.normal[:, 2] > 0.99)
    assert np.all(s.radius > 0) and np.all(np.isfinite(s.area))


def test_pcd_float_rgb_normals_and_default_viewpoint(tmp_path):
    x, y, z, rgb = _organised_plane()
    keep = ~np.isnan(x)
    x, y, z, rgb = x[keep], y[keep], z[keep], rgb[keep]
    packed = pypcd4.PointCloud.encode_rgb(rgb)  # float32 bits, PCL's classic 'rgb'
    normals = np.tile(np.float32([0, 0, -1]), (len(x), 1))
    normals[7] = np.nan  # a row without a normal gets an estimated one
    path = _write_pcd(tmp_path / "n.pcd", {"x": x, "y": y, "z": z, "rgb": packed,
                                          "normal_x": normals[:, 0], "normal_y": normals[:, 1],
                                          "normal_z": normals[:, 2]}, "binary")
    s = read_model(path)
    np.testing.assert_allclose(s.color, srgb_to_linear(rgb / 255.0), atol=1e-6)
    np.testing.assert_allclose(s.normal[:, 2], -1.0, atol=1e-5)  # kept, and the estimate
    # faces the default viewpoint (the origin, in front of the plane at z = 1)


def test_point_set_ply_goes_to_the_surfel_reader(tmp_path):
    g = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2) * 0.1
    path = _write_ply(tmp_path / "pts.ply", np.column_stack([g, np.zeros(100)]))
    assert model_kind(path) == "surfels"
    assert len(read_model(path)) == 100
    _one_line_error(lambda: read_model(path, samples=10), "pts.ply", "meshes only")


# --- bad input -------------------------------------------------------------------------------


def test_bad_inputs_are_one_line_errors_naming_the_file(tmp_path):
    oob = tmp_path / "oob.obj"
    oob.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    _one_line_error(lambda: read_model(oob), "oob.obj", "not a readable OBJ file")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    _one_line_error(lambda: read_model(nan), "nan.obj", "row 1", "field 'z'")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    _one_line_error(lambda: read_model(empty), "empty.obj", "no faces or points")
    strips = _write_ply(tmp_path / "s.ply", np.eye(3, dtype=np.float32),
                        strips=[[0, 1, 2], [0, 1, 9]])
    _one_line_error(lambda: read_model(strips), "s.ply", "row 1", "field 'tristrips'",
                    "out of range")
    junk = tmp_path / "junk.pcd"
    junk.write_bytes(b"\x00\x01 not a pcd")
    _one_line_error(lambda: read_model(junk), "junk.pcd", "not a readable PCD file")
    x, y, z, _ = _organised_plane()
    x[40] = np.inf
    inf = _write_pcd(tmp_path / "inf.pcd", {"x": x, "y": y, "z": z}, "binary")
    _one_line_error(lambda: read_model(inf), "inf.pcd", "row 40", "field 'x'")
    nocol = _write_pcd(tmp_path / "noz.pcd", {"x": x, "y": y}, "binary")
    _one_line_error(lambda: read_model(nocol), "noz.pcd", "field 'z'")
    _one_line_error(lambda: read_model(tmp_path / "a.xyz2"), "no such file")
    (tmp_path / "a.fbx").write_text("x")
    _one_line_error(lambda: read_model(tmp_path / "a.fbx"), "a.fbx", "unknown model file")


def test_scene_names_the_model_in_import_errors(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nf 1 2 3\n")
    (tmp_path / "s.toml").write_text('[[model]]\nfile = "bad.obj"\n')
    _one_line_error(lambda: load_scene(tmp_path / "s.toml"), "s.toml", "model[0]", "bad.obj")


# --- dofsplat convert ------------------------------------------------------------------------


def test_convert_writes_a_surfel_ply_that_reads_back(tmp_path, capsys):
    out = tmp_path / "quad.ply"
    code = main(["convert", str(_textured_quad(tmp_path)), "-o", str(out), "--samples", "800"])
    assert code == 0, capsys.readouterr().err
    assert "surfels from a mesh file" in capsys.readouterr().out
    back = read_surfel_ply(out)
    direct = read_model(_textured_quad(tmp_path), samples=800)
    np.testing.assert_allclose(back.position, direct.position)
    np.testing.assert_allclose(back.area, direct.area)
    np.testing.assert_allclose(back.color, direct.color, atol=1e-6)


def test_convert_failures_leave_nothing_behind(tmp_path, capsys):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    out = tmp_path / "out.ply"
    assert main(["convert", str(bad), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.obj" in err
    assert main(["convert", str(_textured_quad(tmp_path)), "-o", str(tmp_path / "x.obj")]) == 1
    assert "must be a .ply" in capsys.readouterr().err
    assert main(["convert", str(_textured_quad(tmp_path)), "-o",
                 str(tmp_path / "nope" / "o.ply")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["convert", str(_textured_quad(tmp_path)), "-o", "/proc/o.ply"]) == 1
    assert "/proc/o.ply: cannot write in folder /proc" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["bad.obj", "quad.mtl", "quad.png", "quad_neg.obj"])


# --- the curated scenes ----------------------------------------------------------------------

PROCEDURAL = ["chessboard.toml", "partial_occlusion.toml", "leakage.toml"]
REAL = {"bunnies.toml": "stanford-bunny.obj", "igea.toml": "igea.ply",
        "milk_carton.toml": "milk_cartoon_all_small_clorox.pcd", "chameleon.toml": "chameleon.pts"}


def _light_scene(name: str):
    """A scene of scenes/ at 64 x 48, read through the same loader with lighter models (for
    the test's time): meshes sampled with 4000 surfels, shapes at twice their spacing."""
    data = tomllib.loads((REPO / "scenes" / name).read_text())
    data["camera"].update(width=64, height=48)
    for model in data.get("model", []):
        if "shape" in model and "spacing" in model:
            model["spacing"] *= 2
        if Path(model.get("file", "")).suffix in (".obj", ".ply"):
            model["mesh_samples"] = 4000
    return scene_from_dict(data, REPO / "scenes", name)


def _check_render(renderer, scene, min_coc_px):
    image = renderer.render(scene)
    assert image.shape == (48, 64, 4) and np.isfinite(image).all()
    assert image[..., :3].std() > 0.02  # not an empty frame
    # The lens blurs something (the CoC scaled to the scene's own image height).
    assert renderer.stats["max_coc_px"] * 300 / 48 > min_coc_px


@pytest.mark.parametrize("name", PROCEDURAL)
def test_procedural_scenes_render(renderer, name):
    scene = _light_scene(name)
    _check_render(renderer, scene, 10.0)
    if name == "chessboard.toml":
        translucent = {m.name.rsplit(" ", 1)[0] for m in scene.models if m.opacity < 1}
        assert translucent == {"glass queen"}
        assert sum("pawn" in m.name and m.name.endswith("body") for m in scene.models) == 16


def _need_models(*names):
    missing = [n for n in names if not (MODELS / n).is_file()]
    if missing:
        pytest.skip(f"real models not found: {', '.join(missing)} (expected in {MODELS})")


# --- the real models (../shared/models) ------------------------------------------------------


def test_real_bunny_obj():
    _need_models("stanford-bunny.obj")
    s = read_model(MODELS / "stanford-bunny.obj", samples=4000)
    assert 3500 < len(s) <= 4000
    lo, hi = s.position.min(axis=0), s.position.max(axis=0)
    np.testing.assert_allclose(lo, [-0.0947, 0.0330, -0.0619], atol=2e-3)
    np.testing.assert_allclose(hi, [0.0610, 0.1873, 0.0588], atol=2e-3)
    outward = np.einsum("ij,ij->i", s.normal, s.position - s.position.mean(axis=0)) > 0
    assert outward.mean() > 0.85
    np.testing.assert_allclose(s.color, 0.8)  # no colour in the file: 0.8 grey


def test_real_igea_tristrips():
    _need_models("igea.ply")
    loaded = trimesh.load(MODELS / "igea.ply", process=False)
    assert len(getattr(loaded, "faces", ())) == 0  # why the strips are decoded here
    (mesh,) = load_mesh_geometry(MODELS / "igea.ply")
    assert len(mesh.vertices) == 134_345 and len(mesh.faces) == 268_686  # 2V - 4
    assert mesh.is_watertight and mesh.volume > 0
    s = read_model(MODELS / "igea.ply", samples=4000)
    outward = np.einsum("ij,ij->i", s.normal, s.position - s.position.mean(axis=0)) > 0
    assert outward.mean() > 0.95


def test_real_textured_bunny_negative_indices():
    _need_models("bunny10k_textured.obj", "bunny10k_textured.mtl", "TextureDouble_A.png")
    s = read_model(MODELS / "bunny10k_textured.obj", samples=3000)
    assert len(s) > 2500
    assert len(np.unique(np.round(s.color, 3), axis=0)) > 20  # colours from the texture
    # The texture's saturated quadrant (pure red, green, blue cells) is mapped on the model.
    assert (s.color.max(axis=1) - s.color.min(axis=1) > 0.9).mean() > 0.02


def test_real_pcd_scan():
    _need_models("milk_cartoon_all_small_clorox.pcd")
    s = read_model(MODELS / "milk_cartoon_all_small_clorox.pcd")
    assert len(s) == 241_407  # the finite points of the 640 x 480 organised cloud
    assert s.position[:, 2].min() > 0.49 and s.position[:, 2].max() < 2.07
    towards_sensor = np.einsum("ij,ij->i", s.normal, -s.position) > 0  # VIEWPOINT: origin
    assert towards_sensor.all()
    assert len(np.unique(s.color, axis=0)) > 50_000


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_model_scenes_render(renderer, name):
    _need_models(REAL[name])
    _check_render(renderer, _light_scene(name), 8.0)


def _expe_file(path, records, header_extra=""):
    header = ("[Expe/PointSet/Binary/0.1]\nproperty position 12\nproperty radius 4\n"
              f"property normal 12\nproperty color 4\n{header_extra}nofpoints {len(records)}\n"
              "data\n")
    path.write_bytes(header.encode() + records.tobytes())
    return path


def _expe_records(n):
    rec = np.zeros(n, [("p", "<f4", 3), ("r", "<f4"), ("n", "<f4", 3), ("c", "u1", 4)])
    g = np.arange(n)
    rec["p"] = np.stack([g % 10, g // 10, np.zeros(n)], axis=1)
    rec["r"], rec["n"] = 1.0, [0.0, 0.0, 1.0]
    rec["c"] = [255, 128, 0, 7]
    return rec


def test_expe_pts_reader_and_its_errors(tmp_path):
    rec = _expe_records(100)
    s = read_model(_expe_file(tmp_path / "a.pts", rec))
    assert len(s) == 100 and np.allclose(s.normal, [0, 0, 1]) and np.allclose(s.radius, 1.0)
    np.testing.assert_allclose(s.color[0], [1.0, 0.2158605, 0.0], atol=1e-4)  # sRGB decoded
    assert np.all(s.area > 0)
    bad = rec.copy()
    bad["p"][7, 1] = np.nan
    with pytest.raises(DofsplatError, match=r"row 7.*'position'"):
        read_model(_expe_file(tmp_path / "nan.pts", bad))
    cut = tmp_path / "cut.pts"
    cut.write_bytes(_expe_file(tmp_path / "full.pts", rec).read_bytes()[:-5])
    with pytest.raises(DofsplatError, match="truncated"):
        read_model(cut)
    (tmp_path / "junk.pts").write_bytes(b"not an expe file")
    with pytest.raises(DofsplatError, match="not an Expe point set"):
        read_model(tmp_path / "junk.pts")


def test_real_expe_chameleon():
    _need_models("chameleon.pts")
    s = read_model(MODELS / "chameleon.pts")
    assert len(s) == 4594
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=1), 1.0, atol=1e-5)
    lo, hi = s.position.min(axis=0), s.position.max(axis=0)
    np.testing.assert_allclose(hi - lo, [25.8, 45.0, 100.0], atol=0.2)
    assert 0.15 < s.color[:, 1].mean() < 0.35  # greens and browns, decoded from sRGB

"""Placed copies (Scene.placements) traced as Embree instances by the compiled kernels (engine_core/instanced.py,
kernels/geometry.instance_surface), against the same copies written out as triangles (placement.place, the
NumPy core's and the reference's route): the same triangles hit, the same surface at them, and images that agree
statistically (Embree moves the ray into object space, so the last bits of t differ and bit equality is not
expected). Copies are rotated, scaled non-uniformly and mirrored; prototypes are smooth and flat."""
import numpy as np
import pytest

pytest.importorskip("numba")

from engine_core import DebugSwitches, Materials, Placements, Prototype, RenderSettings, Scene, place, render  # noqa
from engine_core.accel import Accel                                  # noqa: E402
from engine_core.instanced import judge                              # noqa: E402
from engine_core.kernels import embree, path                         # noqa: E402
from engine_core.kernels import geometry as kg                       # noqa: E402
from engine_core.kernels.jit import loop                             # noqa: E402
import importlib                                                      # noqa: E402
render_module = importlib.import_module("engine_core.render")

from analytic_scenes import cube, look_at_camera, uv_sphere          # noqa: E402

pytestmark = pytest.mark.skipif(not embree.AVAILABLE, reason="libembree4 not found beside embreex")

CAMERA = dict(eye=(0.0, -12.0, 7.0), target=(0.0, 0.0, 0.0), half_width=0.5)


def _materials(emissive=False):
    return Materials(albedo=[[0.7, 0.7, 0.7], [0.8, 0.3, 0.2], [0.0, 0.0, 0.0]],
                     emission=[[0, 0, 0], [0, 0, 0], [4.0, 3.0, 2.0] if emissive else [0, 0, 0]],
                     metal_f0=[[0, 0, 0], [0, 0, 0], [0.9, 0.9, 0.9]], metal_f90=[[0, 0, 0], [0, 0, 0], [1, 1, 1]],
                     metal_alpha=[0.1, 0.1, 0.2])


def _copies(n=300, seed=1):
    """(proto (n,), world (n, 3, 4) float32): random turns about z, scales 0.5-1.5, every 5th copy stretched
    along its z, every 7th mirrored, every 3rd sheared, on a 10 m square (a little above the ground)."""
    rng = np.random.default_rng(seed)
    world = np.zeros((n, 3, 4), np.float32)
    for i in range(n):
        a, s = rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 1.5)
        m = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]) * s
        if i % 7 == 0:
            m = m @ np.diag([1.0, -1.0, 1.0])
        if i % 5 == 0:
            m = m @ np.diag([1.0, 1.0, 2.0])
        if i % 3 == 0:                            # sheared: a stretch between two turns (a scaled parent's child)
            b = rng.uniform(0, 2 * np.pi)
            turn = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
            m = m @ np.diag([1.0, 0.6, 1.0]) @ turn
        world[i, :, :3] = m
        world[i, :, 3] = (rng.uniform(-5, 5), rng.uniform(-5, 5), 0.4)
    return rng.integers(0, 2, n), world


def placed_scene(n=300, emissive=False, seed=1):
    """A grey ground quad under n copies of a smooth UV sphere (red, object index 3) and a flat cube (metal, or an
    emitter), lit by a grey world."""
    sv, st = uv_sphere(0.3, (0, 0, 0), 24, 12)
    cv, ct = cube(0.25)
    protos = [Prototype(sv.astype(np.float32), st.astype(np.int32), np.full(len(st), 1),
                        (sv / 0.3)[st].astype(np.float32), object_index=3.0),
              Prototype(cv.astype(np.float32), ct.astype(np.int32), np.full(len(ct), 2))]
    proto, world = _copies(n, seed)
    ground = np.array([[-8, -8, 0], [8, -8, 0], [8, 8, 0], [-8, 8, 0]], float)
    return Scene(ground, np.array([[0, 1, 2], [0, 2, 3]]), np.zeros(2, int), _materials(emissive),
                 world_radiance=[0.3, 0.3, 0.35], placements=Placements(protos, proto, world),
                 object_index=np.zeros(2))


@loop
def _trace(scene, o, d, f32, u32, address, prim, copy, t, u, v):
    for i in range(len(o)):
        prim[i], t[i], u[i], v[i] = embree.intersect(scene, f32, u32, address, (o[i, 0], o[i, 1], o[i, 2]),
                                                     (d[i, 0], d[i, 1], d[i, 2]), np.float32(3.0e38))
        copy[i] = embree.copy_of(u32)


def _rays(n, seed=4):
    rng = np.random.default_rng(seed)
    o = np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(1.5, 3.0, n)])
    d = np.column_stack([rng.uniform(-5, 5, (n, 2)), np.full(n, 0.3)]) - o       # down toward the copies
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o.astype(np.float32), d.astype(np.float32)


def _hits(scene, origin):
    """Both accelerators over one scene and the same rays' hits in each: (instanced accel, written-out accel,
    rays, instanced hits (prim, copy, t, u, v), written-out Hits, scene triangle of each instanced hit)."""
    flat = scene.flattened()
    written = Accel(flat.positions, flat.triangles, origin)
    placed = Accel(scene.positions, scene.triangles, origin, placements=scene.placements)
    placed.finish()
    o, d = _rays(40000)
    o = (o - origin).astype(np.float32)                               # the accelerators' frame
    n = len(o)
    prim, copy = np.zeros(n, np.int64), np.zeros(n, np.int64)
    t, u, v = (np.zeros(n, np.float32) for _ in range(3))
    _trace(embree.scene_handle(placed), o, d, *embree.scratch(), prim, copy, t, u, v)
    # the written-out triangle of (copy, prim): the scene's own first, then each copy's in placement order
    pl = scene.placements
    sizes = np.array([len(p.triangles) for p in pl.prototypes])
    first = len(scene.triangles) + np.concatenate([[0], np.cumsum(sizes[pl.proto])])[:-1]
    valid = [np.flatnonzero(judge(p).valid) for p in pl.prototypes]
    keep = np.flatnonzero(_kept(pl))
    tri = np.full(n, -1)
    on_copy = (prim >= 0) & (copy >= 0)
    own = (prim >= 0) & (copy < 0)
    tri[own] = placed.tri_idx[prim[own]]
    c = keep[copy[on_copy]]
    tri[on_copy] = first[c] + np.array([valid[pl.proto[k]][j] for k, j in zip(c, prim[on_copy])], np.int64)
    return placed, written, (o, d), (prim, copy, t, u, v), written.intersect(o, d), tri


def _kept(pl):
    """Which placements an Instanced keeps (all of them in these scenes: finite, invertible)."""
    return np.isfinite(pl.world).all(axis=(1, 2)) & (np.linalg.det(pl.world[:, :, :3].astype(np.float64)) != 0)


def test_instanced_hits_are_the_written_out_triangles():
    scene = placed_scene()
    placed, written, _, (prim, copy, t, _, _), want, tri = _hits(scene, origin=np.array([0.0, -12.0, 7.0]))
    hit = prim >= 0
    assert 0.3 < np.mean(copy >= 0) < 0.99 and np.mean(hit & (copy < 0)) > 0.01     # copies and ground both hit
    assert np.array_equal(hit, want.prim >= 0) or np.mean(hit != (want.prim >= 0)) < 1e-3
    want_tri = np.where(want.prim >= 0, written.tri_idx[np.maximum(want.prim, 0)], -1)
    same = tri == want_tri
    assert same.mean() > 0.999, same.mean()
    both = same & hit
    err = np.abs(t[both] - want.t[both]) / np.maximum(want.t[both], 1.0)      # Embree's t, moved ray vs moved
    assert np.mean(err < 2e-5) > 0.9999 and err.max() < 1e-3, (np.mean(err < 2e-5), err.max())   # triangle
    assert placed.instanced.n_copies_dropped == 0 and len(placed.instanced.proto) == len(scene.placements.proto)


def test_instance_surface_is_the_written_out_surface():
    """At the same triangle and barycentrics, instance_surface gives the point, error bound side, geometric and
    shading normals and the side that surface() gives on the written-out triangle (float32 world vertices against
    float64-moved float32 object vertices: agreement to ~1e-6)."""
    scene = placed_scene()
    placed, written, (o, d), (prim, copy, t, u, v), want, tri = _hits(scene, origin=np.zeros(3))
    pack = path._placed(placed.instanced)
    flat = scene.flattened()
    smooth_normals = flat.normals.astype(np.float64)
    rows = np.flatnonzero((copy >= 0) & (tri == np.where(want.prim >= 0, written.tri_idx[np.maximum(want.prim, 0)],
                                                         -1)))[:1500]
    assert len(rows) > 500
    mirrored = 0
    for i in rows:
        wo = tuple(-np.float64(x) for x in d[i])
        r = pack["proto_base"][pack["copy_proto"][copy[i]]] + prim[i]
        got = kg.instance_surface(pack["proto_vertices"], pack["proto_normals"], pack["proto_corner_normals"], True,
                                  r, pack["copy_xf"], copy[i], u[i], v[i], wo)
        j = want.prim[i]
        ref = kg.surface(written.vertices, written.normals, smooth_normals[written.tri_idx], True, j, u[i], v[i], wo)
        np.testing.assert_allclose(got[0], ref[0], atol=2e-5)                         # p
        assert np.all(np.array(got[1]) >= 0.5 * np.array(ref[1]))                    # p_error covers as much
        assert np.dot(got[2], ref[2]) > 1 - 1e-9 and np.dot(got[3], ref[3]) > 1 - 1e-6   # ng, ns
        assert got[4] == ref[4]                                                       # front
        mirrored += np.linalg.det(scene.placements.world[copy[i], :, :3]) < 0
    assert mirrored > 20                                                              # mirrored copies were hit


def _film(scene, instancing, backend="COMPILED", **kw):
    settings = RenderSettings(backend=backend, debug=DebugSwitches(instancing=instancing), **{
        "samples": 64, "seed": 0, **kw})
    return render(scene, look_at_camera(size=(48, 36), **CAMERA), settings)


def test_instanced_render_agrees_with_written_out():
    """Independent seeds, 16 batches: per-pixel z-test at 99.75 % (>= 98 % of pixels), means within 0.5 %; the
    first-hit passes (Depth, Normal, Object Index) of the same seed agree at >= 99 % of pixels. And the negative
    control: the z-test fails with every copy moved by 10 cm (the copies' radius is 15-45 cm)."""
    scene = placed_scene()
    aovs = ("Depth", "Normal", "Object Index")
    a, stats = _film(scene, True, samples=256, seed=1, error_batches=16)
    b, _ = _film(scene, False, samples=256, seed=2, error_batches=16)
    assert stats.backend == "COMPILED"
    assert _z_pass(a, b) >= 0.98 and abs(a.mean().mean() / b.mean().mean() - 1.0) < 0.005
    same_a, _ = _film(scene, True, samples=16, aovs=aovs)       # the same seed: the same camera rays
    same_b, _ = _film(scene, False, samples=16, aovs=aovs)
    for name in aovs:
        close = np.abs(same_a.pass_pixels(name) - same_b.pass_pixels(name)) <= 1e-3
        assert close.all(axis=-1).mean() >= 0.99, name
    index = same_a.pass_pixels("Object Index")                        # the spheres' 3 (mixed with 0 on their outlines)
    assert index.min() == 0.0 and index.max() == 3.0 and np.mean(index == 3.0) > 0.05
    moved = placed_scene()
    moved.placements.world[:, 0, 3] += np.float32(0.1)
    c, _ = _film(moved, True, samples=256, seed=1, error_batches=16)
    assert _z_pass(c, b) < 0.95


def _z_pass(a, b):
    se = np.sqrt(a.std_error() ** 2 + b.std_error() ** 2)
    return np.mean(np.abs(a.mean() - b.mean()) / np.maximum(se, 1e-12) < 3.02)


def test_instanced_render_is_deterministic_across_threads():
    scene = placed_scene(120)
    one, _ = _film(scene, True, samples=8, threads=1)
    two, _ = _film(scene, True, samples=8, threads=2, wave_size=512)
    np.testing.assert_array_equal(one.mean(), two.mean())


def test_placed_scene_falls_back_to_written_out_triangles():
    """The NumPy core and scenes the compiled bounce does not trace itself (here a transparent lobe) write the
    copies out: the same image as the written-out scene, bit for bit; emissive prototypes are written out (the
    light table samples world triangles) while the rest stay placed."""
    scene = placed_scene(60)
    flat = scene.flattened()
    assert flat.placements is None and len(flat.triangles) == 2 + scene.placements.n_triangles
    numpy_film, stats = _film(scene, True, backend="NUMPY", samples=4)
    np.testing.assert_array_equal(numpy_film.mean(), _film(flat, True, backend="NUMPY", samples=4)[0].mean())
    glass = placed_scene(60)
    glass.materials.transparent[1] = 0.5
    assert not path.can_instance(glass) and path.can_instance(scene)
    unused = placed_scene(60)                     # a shader program on a row no triangle uses: the array route
    unused.materials = Materials(albedo=np.r_[unused.materials.albedo, [[0.5, 0.5, 0.5]]],
                                 emission=np.zeros((4, 3)), programs=[None, None, None, _program()])
    assert not path.can_instance(unused)
    for other in (glass, unused):                 # rendered as asked, written out: the written-out image
        a, _ = _film(other, True, samples=4)
        b, _ = _film(other, False, samples=4)
        np.testing.assert_array_equal(a.mean(), b.mean())
    prepared = render_module.prepare(scene, look_at_camera(**CAMERA), instanced=True)
    assert prepared.accel.instanced is not None and len(prepared.accel.instanced.proto) == 60
    lit = placed_scene(60, emissive=True)
    prepared = render_module.prepare(lit, look_at_camera(**CAMERA), instanced=True)
    cubes = int(np.sum(lit.placements.proto == 1))
    assert lit.features()["emitter_triangles"] == 12 * cubes                      # the copies' emitters counted
    assert len(prepared.accel.instanced.proto) == 60 - cubes                      # the spheres stay placed
    assert len(prepared.accel.tri_idx) == 2 + 12 * cubes                          # the emitting cubes written out
    a, _ = _film(lit, True, samples=128, seed=1, error_batches=16)
    b, _ = _film(lit, False, samples=128, seed=2, error_batches=16)
    assert _z_pass(a, b) >= 0.98 and abs(a.mean().mean() / b.mean().mean() - 1.0) < 0.01


def _program():
    from engine_core.nodes import apply, compile_program, const
    position = apply("input.position", width=3)
    return compile_program({"albedo": apply("tex.checker", position, const([0.8, 0.7, 0.2], 3),
                                            const([0.1, 0.3, 0.6], 3), np.float64(2.0), width=3, output="color")})


def test_bad_prototypes_are_refused():
    """Placements check their prototypes' arrays: an index out of range (Embree would read past the vertices) and
    arrays of another length raise."""
    sv, st = uv_sphere(0.3, (0, 0, 0), 8, 4)
    for kw in (dict(triangles=np.r_[st, [[0, 1, len(sv)]]]), dict(triangles=np.r_[st, [[-1, 0, 1]]]),
               dict(material_idx=np.zeros(3, int))):
        args = dict(positions=sv.astype(np.float32), triangles=st, material_idx=np.zeros(len(st), int))
        args.update(kw)
        if "triangles" in kw:
            args["material_idx"] = np.zeros(len(args["triangles"]), int)
        with pytest.raises(ValueError):
            Placements([Prototype(**args)], np.zeros(2, int), np.zeros((2, 3, 4), np.float32))


def test_bad_copies_are_dropped_and_counted():
    """A copy with a NaN in its matrix, one of zero scale and one stretched beyond float32's reach are dropped with
    their triangles counted (non-finite, far); the image stays finite and the other copies render."""
    scene = placed_scene(40)
    world = scene.placements.world
    world[3, 0, 0] = np.nan
    world[5, :, :3] = 0.0
    world[8, :, :3] *= np.float32(1e19)
    sizes = np.array([len(p.triangles) for p in scene.placements.prototypes])[scene.placements.proto]
    film, stats = _film(scene, True, samples=4)
    assert np.isfinite(film.mean()).all()
    assert stats.triangles_nonfinite >= sizes[3] and stats.triangles_far >= sizes[8]
    placed = Accel(scene.positions, scene.triangles, np.zeros(3), placements=scene.placements)
    assert placed.instanced.n_copies_dropped == 3 and len(placed.instanced.proto) == 37
    cube = scene.placements.prototypes[1]                     # a NaN vertex of a prototype: counted per copy
    cube.positions = cube.positions.copy()
    cube.positions[0] = np.nan
    placed = Accel(scene.positions, scene.triangles, np.zeros(3), placements=scene.placements)
    kept_cubes = np.sum(scene.placements.proto[[i for i in range(40) if i not in (3, 5, 8)]] == 1)
    bad = int(np.sum(np.isin(cube.triangles, 0).any(axis=1)))
    assert placed.instanced.n_nonfinite == sizes[3] + bad * kept_cubes       # the NaN copy's, the cubes'


def test_flattened_scene_is_place_of_every_copy():
    scene = placed_scene(30)
    flat = scene.flattened()
    pl = scene.placements
    out = place(pl.prototypes, pl.proto, pl.world)
    np.testing.assert_array_equal(flat.positions[4:], out["positions"])
    np.testing.assert_array_equal(flat.triangles[2:], out["triangles"] + 4)
    np.testing.assert_array_equal(flat.material_idx, np.r_[0, 0, out["material_idx"]])
    np.testing.assert_array_equal(flat.object_index[2:], out["object_index"])
    assert np.allclose(flat.normals[:2], (0.0, 0.0, 1.0))                      # the ground's face normal
    assert "30 placed copies of 2 meshes" in scene.describe()
    some = scene.flattened(np.array([True, False]))
    assert len(some.placements.proto) == np.sum(pl.proto == 1) and np.all(some.placements.proto == 1)


def test_farm_splits_of_a_placed_scene_equal_render(tmp_path):
    """The farm keeps the copies placed through its files (placements are geometry) and renders them as render()
    does (as instances here): two splits merge to render()'s film bit for bit."""
    from engine_core import farm
    scene = placed_scene(60)
    camera = look_at_camera(size=(24, 18), **CAMERA)
    settings = RenderSettings(samples=8, seed=3, backend="COMPILED")
    reference, _ = render(scene, camera, settings)
    frame = farm.save_frame(tmp_path, 1, scene, camera, settings)
    loaded, *_ = farm.load_frame(frame)
    assert len(loaded.placements.proto) == 60 and len(loaded.triangles) == 2
    results = [farm.render_split(frame, 0, 4), farm.render_split(frame, 4, 8)]
    assert render_module.instanced(loaded, settings)
    merged = farm.merge(camera.width, camera.height, settings.error_batches, results)
    np.testing.assert_array_equal(merged.mean(), reference.mean())

"""F12 through bpy: the furnace is exact, the Cornell box matches Cycles in absolute radiance, errors are reported."""
import math
from statistics import NormalDist

import bpy
import numpy as np
import pytest

import addon_loader
from kajiya_testing import REPO, open_with_kajiya, read_exr, render_to_exr
from references import read_reference


def test_furnace_sphere_is_point_eight(open_scene, tmp_path):
    scene, meta = open_scene("furnace")
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples = 16
    img = render_to_exr(scene, tmp_path / "furnace.exr")
    rgb, alpha = img[..., :3], img[..., 3]
    rows = meta["expected"]["pixel_map"] if "pixel_map" in meta["expected"] else None
    sphere = rgb.min(axis=2) < 0.8 + 1e-4      # fallback mask if the sidecar carries none
    if rows is not None:
        sphere = np.array([[c == "#" for c in row] for row in rows])
        background = np.array([[c == "." for c in row] for row in rows])
        assert np.all(np.abs(rgb[background] - 1.0) < 1e-6)
    assert sphere.sum() > 300
    assert np.all(np.abs(rgb[sphere] - 0.8) < 0.008)           # the bar: 1 %
    assert np.all(np.abs(rgb[sphere] - 0.8) < 1e-5)            # and in fact exact to float32
    assert np.all(alpha == 1.0)


@pytest.fixture(scope="module")
def cornell_reference():
    ref = read_reference(REPO / "tests" / "refs" / "cornell_box_cycles.exr")
    return ref.mean, ref.stderr


@pytest.fixture(scope="module")
def cornell_kajiya(kajiya, tmp_path_factory):
    """Kajiya's Cornell box at 256x256, 64 spp, through bpy.ops.render.render (the artist's F12)."""
    scene = open_with_kajiya("cornell_box", samples=64)
    scene.kajiya.max_bounces = scene.cycles.max_bounces       # the reference's bounce limit
    return render_to_exr(scene, tmp_path_factory.mktemp("cornell") / "cornell.exr")


def test_cornell_box_mean_matches_cycles(cornell_kajiya, cornell_reference):
    ref, _ = cornell_reference
    kaj = cornell_kajiya[..., :3]
    assert kaj.shape == ref.shape == (256, 256, 3)
    ratio = kaj.mean(axis=(0, 1)) / ref.mean(axis=(0, 1))
    assert np.all(np.abs(ratio - 1.0) < 0.02), ratio


def test_cornell_box_orientation(cornell_kajiya, cornell_reference):
    """Red wall on the left, light at the top: rows and columns are not flipped."""
    kaj = cornell_kajiya[..., :3]
    ref, _ = cornell_reference
    left, right = kaj[:, :40].mean(axis=(0, 1)), kaj[:, -40:].mean(axis=(0, 1))
    assert left[0] > 2 * left[1] and right[1] > 2 * right[0]
    light_rows = np.flatnonzero(kaj.max(axis=(1, 2)) > 10.0)     # pixels that see the emitter (radiance 15)
    assert len(light_rows) and light_rows.max() < 64
    corr = np.corrcoef(kaj.ravel(), ref.ravel())[0, 1]
    flipped = np.corrcoef(kaj[::-1].ravel(), ref.ravel())[0, 1]
    assert corr > 0.9 > flipped


def _blocks(a, k=2):
    h, w, c = a.shape
    return a.reshape(h // k, k, w // k, k, c).mean(axis=(1, 3))


def test_cornell_box_per_pixel_against_cycles(kajiya, cornell_reference):
    """Per-pixel z-test of Kajiya's 64 spp estimate against Cycles' 1024 spp mean, on 2x2 pixel blocks
    (Šidák-corrected over all blocks and channels; pass when >= 99.75 % of blocks pass, Mitsuba's rule).

    Standard errors: Kajiya's from its own float64 running variance, Cycles' from the spread of its 4 seeds.
    Why 2x2 blocks: pixels on the open front edge of the ceiling are 70 % black world and 30 % a ceiling whose
    samples are heavy-tailed (measured at pixel (4, 115): 71 % zeros, p99.9 = 1.06 against a mean of 0.04), so
    a 64-sample variance is not yet normal there; single pixels pass at 99.71 %, 2x2 blocks at 99.93 %. The
    scene is exported through bpy and rendered by the core, which exposes the per-pixel variance.
    """
    from kajiya.engine_core import RenderSettings, render

    b_scene, _ = addon_loader.open_scene("cornell_box")
    scene, camera, _ = addon_loader.export_open_scene(256, 256)
    film, _ = render(scene, camera, RenderSettings(samples=64, max_bounces=b_scene.cycles.max_bounces, seed=11))
    ref, ref_se = cornell_reference
    kaj, var = _blocks(film.mean()), (_blocks(film.std_error() ** 2) + _blocks(ref_se ** 2)) / 4.0
    ref = _blocks(ref)
    alpha = 1.0 - (1.0 - 0.01) ** (1.0 / kaj.size)            # Šidák over every block and channel
    z_crit = NormalDist().inv_cdf(1.0 - alpha / 2.0)

    def pass_rate(estimate):
        return np.all(np.abs(estimate - ref) < z_crit * np.sqrt(var + 1e-12), axis=2).mean()

    assert pass_rate(kaj) >= 0.9975, (pass_rate(kaj), z_crit)
    # negative control: a 3 % brighter image fails the same test
    assert pass_rate(1.03 * kaj) < 0.9975


def test_render_error_is_reported_and_next_render_works(open_scene, tmp_path, capsys):
    scene, _ = open_scene("furnace")
    scene.render.engine = 'KAJIYA'
    camera = scene.camera
    scene.camera = None
    scene.render.filepath = str(tmp_path / "nocam.exr")
    scene.render.use_file_extension = False
    try:
        bpy.ops.render.render(write_still=True)
        raised = None
    except RuntimeError as exc:
        raised = str(exc)
    assert raised is not None and "camera" in raised.lower()
    scene.camera = camera
    scene.kajiya.samples = 2
    img = render_to_exr(scene, tmp_path / "after.exr")
    assert np.isfinite(img).all() and img[..., :3].max() > 0.5


def test_same_seed_same_image_through_blender(open_scene, tmp_path):
    scene, _ = open_scene("cornell_box")
    scene.render.engine = 'KAJIYA'
    scene.render.resolution_percentage = 25                    # 64 x 64
    scene.kajiya.samples = 4
    scene.kajiya.seed = 5
    a = render_to_exr(scene, tmp_path / "a.exr")
    b = render_to_exr(scene, tmp_path / "b.exr")
    scene.kajiya.seed = 6
    c = render_to_exr(scene, tmp_path / "c.exr")
    assert a.shape == (64, 64, 4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_render_cycles_once_renders_a_scene_once_and_refuses_another(kajiya, tmp_path):
    """The tests' memo of Cycles images for fixtures that run per backend: the second call is a copy of the first
    image (Cycles is not run again: its output file is not written), and another scene under the same key fails."""
    from kajiya_testing import background_world, empty_scene, render_cycles
    scene = empty_scene(4)
    background_world(scene, 0.5)
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera                               # it sees the world alone
    key = (__name__, "memo", tmp_path.name)
    first = render_cycles(scene, tmp_path / "a.exr", samples=1, once=key)
    assert np.array_equal(first, read_exr(tmp_path / "a.exr")) and first[..., :3].min() > 0
    first[:] = -1.0                                     # the memo hands out copies
    again = render_cycles(scene, tmp_path / "b.exr", samples=1, once=key)
    assert not (tmp_path / "b.exr").exists()
    assert np.array_equal(again, read_exr(tmp_path / "a.exr"))
    assert render_cycles(scene, tmp_path / "c.exr", samples=1, seed=7, once=key) is not None   # another seed runs
    assert (tmp_path / "c.exr").exists()
    bpy.ops.mesh.primitive_plane_add()
    with pytest.raises(AssertionError, match="was given another scene"):
        render_cycles(scene, tmp_path / "d.exr", samples=1, once=key)

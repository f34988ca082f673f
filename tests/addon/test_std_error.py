"""Std Error is calibrated: on scenes with a Cycles reference, RMS(true error) / RMS(Std Error) is in [0.75, 1.33];
the relative error reaches the stats and the EXR header."""
import bpy
import numpy as np
import pytest

import addon_loader
from kajiya_testing import REPO, open_with_kajiya
from references import read_reference

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _calibration(name, size, batches):
    from kajiya.engine_core import RenderSettings, render
    addon_loader.open_scene(name)
    scene, camera, _ = addon_loader.export_open_scene(*size)
    reference = read_reference(REPO / "tests" / "refs" / f"{name}_cycles.exr")
    ref, ref_se = reference.mean, reference.stderr
    film, _ = render(scene, camera, RenderSettings(samples=64, max_bounces=bpy.context.scene.kajiya.max_bounces,
                                                   seed=3, error_batches=batches))
    true_ms = np.mean((film.mean() - ref) ** 2) - np.mean(ref_se ** 2)      # the reference's noise removed
    return np.sqrt(true_ms) / np.sqrt(np.mean(film.std_error() ** 2))


@pytest.mark.parametrize("name,size", [("cornell_box", (256, 256)), ("spheres", (128, 96))])
def test_std_error_is_calibrated(kajiya, name, size):
    ratio = _calibration(name, size, batches=2)
    # measured: 1.01 (Cornell box), 1.02 (spheres)
    assert 0.75 <= ratio <= 1.33, ratio


def test_iid_formula_on_stratified_samples_is_not_calibrated(kajiya):
    # negative control: one scramble's sample variance overstates the error of the stratified mean (measured 0.32)
    assert _calibration("cornell_box", (256, 256), batches=1) < 0.75


def _render_stamped(scene, path):
    """Render ``scene`` to an EXR with metadata and return its header as strings."""
    import OpenEXR
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.use_stamp = True
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    with OpenEXR.File(str(path)) as f:
        return {k: str(v) for k, v in f.header().items()}


def test_relative_error_in_exr_header(kajiya, tmp_path):
    scene = open_with_kajiya("furnace", samples=8)
    scene.kajiya.seed = 42
    scene.view_layers[0].kajiya.use_pass_std_error = True
    header = _render_stamped(scene, tmp_path / "stamped.exr")
    assert header["Kajiya Seed"] == "42" and header["Kajiya Samples"] == "8", header
    assert float(header["Kajiya Relative Error"].split()[0]) > 0, header


def test_noise_threshold_stops_an_f12_render_early(kajiya, tmp_path):
    scene = open_with_kajiya("cornell_box", samples=4096)
    scene.render.resolution_percentage = 25
    scene.kajiya.noise_threshold = 0.05
    header = _render_stamped(scene, tmp_path / "halted.exr")
    spp = int(header["Kajiya Samples"])
    rel = float(header["Kajiya Relative Error"].split()[0])
    # the waves already running when the target is met (at most two per worker) still land in the film, so the
    # final estimate may sit a little above the target (measured: 0.046 with threads, 0.056 with forked workers
    # after a firefly in the last 2 spp); how many land depends on the machine's timing, so the bound is loose and
    # spp < 4096 is what catches a halt that does not work
    assert 2 <= spp < 4096 and rel <= 1.5 * 0.05, (spp, rel)

"""The seed's "one sample per cell", measured: stratified sampling beats independent sampling at equal spp."""
import numpy as np

import addon_loader
from kajiya_testing import REPO
from references import read_reference


def test_stratified_beats_independent_on_cornell_box(kajiya):
    from kajiya.engine_core import RenderSettings, render

    reference = read_reference(REPO / "tests" / "refs" / "cornell_box_cycles.exr")
    ref, ref_var = reference.mean, np.mean(reference.stderr ** 2)
    addon_loader.open_scene("cornell_box")
    scene, camera, _ = addon_loader.export_open_scene(256, 256)
    mse = {}
    for stratified in (False, True):
        film, _ = render(scene, camera, RenderSettings(samples=16, max_bounces=8, seed=1, stratified=stratified))
        mse[stratified] = np.mean((film.mean() - ref) ** 2) - ref_var   # the reference's own noise removed
    # measured: 0.0040 (independent) vs 0.00067 (stratified), a 6x lower MSE at 16 spp
    assert mse[True] < 0.5 * mse[False], mse

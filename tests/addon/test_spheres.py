"""Mirror, glass and GGX-metal spheres under an area light (blend_scenes/spheres.blend) against Cycles: absolute
radiance (image mean within 2 %) and noise (relMSE at 64 spp at most 1.5x Cycles' at 64 spp), both measured
against the converged Cycles reference (tests/refs/spheres_cycles.exr, 4 seeds x 1024 spp)."""
import numpy as np
import pytest

from kajiya_testing import REPO, open_with_kajiya, render_cycles, render_to_exr
from references import read_reference

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

SEEDS = 4


@pytest.fixture(scope="module")
def reference():
    ref = read_reference(REPO / "tests" / "refs" / "spheres_cycles.exr")
    return ref.mean, ref.stderr


def rel_mse(image, ref, ref_se):
    """mean((x - r)^2 / (r^2 + 0.01)), less the reference's own share of it (its standard error)."""
    return np.mean((image - ref) ** 2 / (ref ** 2 + 0.01)) - np.mean(ref_se ** 2 / (ref ** 2 + 0.01))


@pytest.fixture(scope="module")
def renders(backend_module, kajiya, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spheres")
    out = {"kajiya": [], "cycles": []}
    for seed in range(SEEDS):
        scene = open_with_kajiya("spheres", samples=64)
        scene.kajiya.seed = seed
        out["kajiya"].append(render_to_exr(scene, tmp / f"k{seed}.exr")[..., :3])
        out["cycles"].append(render_cycles(scene, tmp / f"c{seed}.exr", 64, seed=100 + seed,
                                           max_bounces=scene.kajiya.max_bounces, once=__name__)[..., :3])
    return out


def test_spheres_mean_matches_cycles(renders, reference):
    ref, _ = reference
    ratio = np.mean(renders["kajiya"], axis=0).mean(axis=(0, 1)) / ref.mean(axis=(0, 1))
    assert np.all(np.abs(ratio - 1.0) < 0.02), ratio
    single = renders["kajiya"][0].mean(axis=(0, 1)) / ref.mean(axis=(0, 1))        # one 64-spp render alone
    assert np.all(np.abs(single - 1.0) < 0.02), single


def test_spheres_noise_within_one_and_a_half_of_cycles(renders, reference):
    ref, ref_se = reference
    kaj = np.mean([rel_mse(x, ref, ref_se) for x in renders["kajiya"]])
    cyc = np.mean([rel_mse(x, ref, ref_se) for x in renders["cycles"]])
    # measured (6 seeds): 0.112 vs 0.115, ratio 0.97; it was 1.63 before Russian roulette undid glass's 1/eta^2
    assert kaj <= 1.5 * cyc, (kaj, cyc)

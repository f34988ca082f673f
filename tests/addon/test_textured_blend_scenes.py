"""The textured scenes of blend_scenes/ (build_textured_scenes.py) against their Cycles references (TESTING.md F).

Each scene is opened from its .blend (as saved by Blender 4.2, images packed), rendered by Kajiya at 64 spp and
compared with tests/refs/<name>_cycles.exr (tests/refs/make_refs.py): the converged Cycles image (4 seeds x
1024 spp) and one Cycles render at 64 spp of another seed, which sets the noise floor. Kajiya passes when
relMSE(Kajiya, ref) <= 2 x relMSE(Cycles_64, ref) + 1e-4 and every channel of the image mean is within 2 %.
Negative controls: the same rule fails when the texture named by the sidecar ("checks.negative_control") is
unlinked (the floor's image, the normal maps, the leaves' alpha), so the comparison can see what is tested."""
import json

import bpy
import numpy as np
import pytest

from kajiya_testing import REPO, open_with_kajiya, render_to_exr
from references import read_reference

pytestmark = pytest.mark.usefixtures("kajiya")

SPP, SEED = 64, 1
RATIO, EPS, MEAN_TOL = 2.0, 1e-4, 0.02
SCENES = ["textured_room", "normal_mapped", "alpha_leaves"]
# Scenes where Kajiya is known not to match Cycles yet: name -> reason with the measured figures (xfail, not strict).
KNOWN_MISMATCH = {}
if bpy.app.version < (4, 5):
    KNOWN_MISMATCH["normal_mapped"] = (
        "the reference is Cycles 5.0's, whose bump shadowing term (microfacet, from 4.5) Kajiya follows on 4.5+; on "
        "4.2 Kajiya follows 4.2's Cycles (Chiang et al.'s term): relMSE 5.9e-3 against the 5.0 reference (limit "
        "1.8e-3), mean 1.015 / 1.006 / 0.997; against 4.2's own Cycles (2 x 512 spp) it is 1.24e-3 with that "
        "Cycles' 64-spp floor at 8.2e-4, means within 0.13 %; 4.5 and 5.3 pass at 1.27e-3")


def rel_mse(x, ref):
    return float(np.mean((x - ref) ** 2 / (ref ** 2 + 0.01)))


def sidecar(name):
    return json.loads((REPO / "blend_scenes" / f"{name}.json").read_text())


def reference(name):
    """(converged Cycles RGB, Cycles 64-spp RGB), (H, W, 3) float64, rows top to bottom."""
    ref = read_reference(REPO / sidecar(name)["reference"])
    return ref.mean, ref.layers["cycles64"]


def render_kajiya(name, tmp_path, tag, unlink=()):
    """Open blend_scenes/<name>.blend, optionally unlink (material, Principled input) pairs, render with Kajiya."""
    scene = open_with_kajiya(name, samples=SPP)
    scene.kajiya.seed = SEED
    for material, socket in unlink:
        tree = bpy.data.materials[material].node_tree
        bsdf = next(n for n in tree.nodes if n.type == 'BSDF_PRINCIPLED')
        links = list(bsdf.inputs[socket].links)
        assert links, f"{material}.{socket} is not linked"
        for link in links:
            tree.links.remove(link)
    return render_to_exr(scene, tmp_path / f"{name}_{tag}.exr")[..., :3]


def figures(image, ref, low):
    floor = rel_mse(low, ref)
    return {"rel_mse": rel_mse(image, ref), "floor": floor, "limit": RATIO * floor + EPS,
            "mean_ratio": (image.mean(axis=(0, 1)) / ref.mean(axis=(0, 1))).round(4).tolist()}


def passes(f):
    return f["rel_mse"] <= f["limit"] and all(abs(r - 1.0) < MEAN_TOL for r in f["mean_ratio"])


def _param(name):
    marks = [pytest.mark.xfail(strict=False, reason=KNOWN_MISMATCH[name])] if name in KNOWN_MISMATCH else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", [_param(n) for n in SCENES])
def test_textured_scene_at_cycles_noise_floor(name, tmp_path):
    ref, low = reference(name)
    kaj = render_kajiya(name, tmp_path, "kajiya")
    f = figures(kaj, ref, low)
    print(f"{name}: {f}")
    assert kaj.shape == ref.shape
    assert f["rel_mse"] <= f["limit"], f
    assert all(abs(r - 1.0) < MEAN_TOL for r in f["mean_ratio"]), f


@pytest.mark.parametrize("name", SCENES)
def test_negative_control_fails_the_rule(name, tmp_path):
    control = sidecar(name)["checks"]["negative_control"]
    unlink = [(control["material"], control["unlink"])]
    if "also" in control:
        unlink.append((control["also"]["material"], control["also"]["unlink"]))
    ref, low = reference(name)
    f = figures(render_kajiya(name, tmp_path, "control", unlink), ref, low)
    print(f"{name} without {unlink}: {f}")
    assert not passes(f), f

"""The Material Output's Displacement as Cycles' Bump Only method, against the Cycles of the same bpy
(addon/export/materials.py _displacement_normal, nodes/vectors.py displacement_bump).

Cycles (ShaderGraph::bump_from_displacement) adds a Bump node of Strength 1, Distance 1 and Filter Width 0.1 whose
height is the displacement vector projected on the normal, evaluated at the hit and at two positions shifted over
the ray's footprint, and sets its normal for every closure whose Normal is unlinked. The scenes: a sun-lit unit
plane seen from above by an orthographic camera (the bump scene of test_nodes_normals.py), the height
0.04 sin(14 x) + 0.03 sin(9 y + 1) of world Position through Math nodes, into a Displacement node (or a Vector
Displacement of (h, h, h)) into the Output's Displacement. TESTING.md F: image mean within 1 % and
relMSE(Kajiya, reference) <= 2 x relMSE(Cycles at the same spp, reference) + 1e-4, Kajiya and Cycles at 32 spp,
the reference Cycles at 512. Covered: Diffuse and Principled, Scale, Midlevel (no effect on a bump, as in Cycles),
World and Object space (the plane scaled 2: Object space doubles the offset; turned and scaled 3 along its normal),
Vector Displacement in tangent space, a Bump node stacked on the displaced normal, no Bump Map Correction on the
displacement's own bump (Cycles' term measures against sd->N, which that bump overwrites). Negative controls: the
displacement ignored, inverted, at another Scale and in the wrong space, the stacked Bump on the smooth normal, the
correction applied: each fails. The fallback of true displacement (one warning) and the closure left exactly as it
was without a varying displacement are checked on the exporter.
"""
import math

import bpy
import numpy as np
import pytest

import nodes_rig as R
from kajiya_testing import background_world, empty_scene, ortho_camera, rel_mse, render_cycles, render_to_exr

pytestmark = pytest.mark.usefixtures("kajiya")

RES = 48
SPP, REF_SPP = 32, 512
FLOOR_EPS = 1e-4

# name -> (shader, node, space, Scale, Midlevel, (the plane's mesh size, object scale, rotation about z, degrees))
UNIT = (1.0, (1.0, 1.0, 1.0), 0.0)
DOUBLED = (0.5, (2.0, 2.0, 2.0), 0.0)            # 1 m wide in the world, object space twice the world's
CASES = {
    "diffuse_world": ("diffuse", "DISPLACEMENT", 'WORLD', 1.0, 0.5, UNIT),
    "diffuse_object": ("diffuse", "DISPLACEMENT", 'OBJECT', 0.5, 0.0, DOUBLED),
    # turned and scaled along its normal only: the normal transform's length (3) scales the object-space offset
    "diffuse_object_turned": ("diffuse", "DISPLACEMENT", 'OBJECT', 0.25, 0.5, (1.5, (1.0, 1.0, 3.0), 30.0)),
    "principled_world": ("principled", "DISPLACEMENT", 'WORLD', 0.7, 0.2, UNIT),
    "vector_tangent": ("diffuse", "VECTOR", 'TANGENT', 0.5, 0.0, DOUBLED),
}



def _height(tree):
    """0.04 sin(14 x) + 0.03 sin(9 y + 1) of world Position (m): the output socket."""
    return R.sine_height(tree, tree.nodes.new("ShaderNodeNewGeometry").outputs["Position"])


def _material(name, shader, node, space, scale, midlevel):
    """A Diffuse (0.8) or Principled (base 0.8, roughness 0.5) surface and, into the Output's Displacement, a
    Displacement node of the height (or a Vector Displacement of (h, h, h)) of this space, Scale, Midlevel."""
    mat = bpy.data.materials.new(name)
    if not mat.node_tree:
        mat.use_nodes = True
    tree = mat.node_tree
    for n in [n for n in tree.nodes if n.type != 'OUTPUT_MATERIAL']:
        tree.nodes.remove(n)
    out = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    if shader == "diffuse":
        bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    else:
        bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
        bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.5
    tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    height = _height(tree)
    if node == "DISPLACEMENT":
        disp = tree.nodes.new("ShaderNodeDisplacement")
        tree.links.new(height, disp.inputs["Height"])
    else:
        disp = tree.nodes.new("ShaderNodeVectorDisplacement")
        combine = tree.nodes.new("ShaderNodeCombineXYZ")
        for i in range(3):
            tree.links.new(height, combine.inputs[i])
        tree.links.new(combine.outputs[0], disp.inputs["Vector"])
    disp.space = space
    disp.inputs["Scale"].default_value, disp.inputs["Midlevel"].default_value = scale, midlevel
    tree.links.new(disp.outputs[0], out.inputs["Displacement"])
    return mat


def _scene(case, **override):
    """The case's plane (covering the view: a mesh of ``size``, scaled and turned), a sun (3 W/m^2, angle 0) at 30
    degrees from the zenith, black world, max_bounces 1; ``override`` changes space, scale, midlevel, the method
    or unlinks the Displacement."""
    shader, node, space, scale, midlevel, (size, object_scale, turn) = CASES[case]
    space, scale, midlevel = override.get("space", space), override.get("scale", scale), \
        override.get("midlevel", midlevel)
    sc = empty_scene(RES)
    background_world(sc, 0.0, name="black")
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = 3.0, 0.0
    sun.rotation_euler = tuple(math.radians(a) for a in (30, 0, 40))
    sc.collection.objects.link(sun)
    sc.kajiya.max_bounces = 1
    ortho_camera(sc, (0.5, 0.5, 2.0), (0.0, 0.0, 0.0), 1.0)
    bpy.ops.mesh.primitive_plane_add(size=size, location=(0.5, 0.5, 0.0), rotation=(0.0, 0.0, math.radians(turn)))
    plane = bpy.context.active_object
    plane.scale = object_scale
    plane.data.materials.append(_material(case, shader, node, space, scale, midlevel))
    if override.get("method"):
        _set_method(plane.data.materials[0], override["method"])
    if override.get("unlinked"):
        tree = plane.data.materials[0].node_tree
        out = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
        tree.links.remove(out.inputs["Displacement"].links[0])
    return sc


def _set_method(mat, method):
    if hasattr(mat, "displacement_method"):
        mat.displacement_method = method
    else:
        mat.cycles.displacement_method = method


def _kajiya(sc, path, samples=SPP, seed=1):
    sc.render.engine = 'KAJIYA'
    sc.kajiya.samples, sc.kajiya.seed = samples, seed
    return render_to_exr(sc, path)[..., :3]


def _agreement(kajiya, cycles, reference):
    """(Kajiya mean / reference mean, relMSE(Kajiya, ref), relMSE(Cycles at equal spp, ref))."""
    return kajiya.mean() / reference.mean(), rel_mse(kajiya, reference), rel_mse(cycles, reference)


def _passes(kajiya, cycles, reference):
    ratio, rk, rc = _agreement(kajiya, cycles, reference)
    return abs(ratio - 1.0) < 0.01 and rk <= 2.0 * rc + FLOOR_EPS


@pytest.fixture(scope="module")
def renders(kajiya, tmp_path_factory):
    """{case: (Kajiya, Cycles at SPP, Cycles at REF_SPP)}, (H, W, 3) float64."""
    out = {}
    for case in CASES:
        path = tmp_path_factory.mktemp(case)
        sc = _scene(case)
        kajiya_image = _kajiya(sc, path / "kajiya.exr")
        cycles = [render_cycles(sc, path / f"cycles_{spp}.exr", spp, seed=seed, max_bounces=1)[..., :3]
                  for spp, seed in ((SPP, 7), (REF_SPP, 3))]
        out[case] = (kajiya_image, *cycles)
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_displacement_bump_matches_cycles(renders, case):
    """Measured (48 px, 32 spp against 512; 5.3.1 and 4.2.23 alike, to the third digit): the diffuse cases (the same
    surface three ways: World at Scale 1; Object at Scale 0.5 on a plane scaled 2; tangent-space (h, h, h) likewise)
    mean 1.0000, relMSE 5.3e-9 against Cycles' own 3.4e-7, worst pixel 0.04 %; turned and scaled 3 along its
    normal 2.6e-9 against 1.6e-7; Principled mean 0.9988, 1.5e-6 against 2.4e-7 (its glossy lobe: within the
    rule's 1e-4), worst 0.19 %. Kajiya against Cycles' Bump-node plane (Distance 1, Filter Width 0.1, correction
    off) gives the same figures, and Cycles' displaced plane equals that one to 1.4e-6 (4.2: 4e-7)."""
    kajiya, cycles, reference = renders[case]
    assert _passes(kajiya, cycles, reference), _agreement(kajiya, cycles, reference)


def test_no_bump_map_correction_on_the_displacement_bump(renders, tmp_path, monkeypatch):
    """Cycles writes the bump from displacement into sd->N, against which its Bump Map Correction measures a
    closure's normal: the term is 1 there (its displaced plane equals its Bump-node plane with the correction off,
    to 1e-6). Kajiya leaves it out too: the diffuse mean within 2e-4 (measured 1.00000 on 5.3.1 and 4.2.23); with
    the term applied (the negative control) 0.21 % dark on 5.3 (4.5+'s term), 0.067 % on 4.2 (Chiang's), which
    the noise-floor rule alone would let pass."""
    from kajiya.addon.export import materials
    kajiya, _, reference = renders["diffuse_world"]
    assert abs(kajiya.mean() / reference.mean() - 1.0) < 2e-4, kajiya.mean() / reference.mean()
    original = materials._bump_correction
    monkeypatch.setattr(materials, "_bump_correction", lambda b_mat, *rest: original(b_mat))
    corrected = _kajiya(_scene("diffuse_world"), tmp_path / "corrected.exr")
    assert abs(corrected.mean() / reference.mean() - 1.0) > 5e-4, corrected.mean() / reference.mean()


def test_the_displacement_bends_the_normal(renders):
    """The reference is far from flat (the negative controls below have something to miss)."""
    _, _, flat_ref = renders["diffuse_world"]
    assert flat_ref.std() > 0.05 * flat_ref.mean()


def _stacked_scene():
    """diffuse_world with a Bump node (Distance 0.03, Filter Width 0.1, height sin(11 v) of UV, Normal unlinked) in
    the Diffuse's Normal: in Cycles its unlinked Normal is sd->N, which the displacement's bump has already bent.
    Bump Map Correction off: Cycles measures it against the displaced normal, Kajiya against the smooth one (with
    it on, measured 5.3.1: mean 0.9974, relMSE 9.3e-6 against 7.5e-7)."""
    sc = _scene("diffuse_world")
    mat = sc.objects["Plane"].data.materials[0]
    mat.cycles.use_bump_map_correction = False
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == 'BSDF_DIFFUSE')
    sep = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], sep.inputs[0])
    mul = tree.nodes.new("ShaderNodeMath")
    mul.operation, mul.inputs[1].default_value = 'MULTIPLY', 11.0
    tree.links.new(sep.outputs[1], mul.inputs[0])
    sine = tree.nodes.new("ShaderNodeMath")
    sine.operation = 'SINE'
    tree.links.new(mul.outputs[0], sine.inputs[0])
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.03
    if "Filter Width" in bump.inputs:
        bump.inputs["Filter Width"].default_value = 0.1
    tree.links.new(sine.outputs[0], bump.inputs["Height"])
    tree.links.new(bump.outputs[0], bsdf.inputs["Normal"])
    return sc


def _smooth_normal():
    from kajiya.engine_core.nodes import expr
    return expr.apply("input.normal", width=3)


def test_a_bump_node_stacks_on_the_displaced_normal(tmp_path, monkeypatch):
    """Measured (5.3.1): mean 1.0000, relMSE 1.2e-8 against Cycles' own 7.4e-7; the Bump node on the smooth
    normal instead (the displacement lost under it: the negative control) fails the rule."""
    from kajiya.addon.export.nodes import vectors
    sc = _stacked_scene()
    kajiya = _kajiya(sc, tmp_path / "kajiya.exr")
    cycles, reference = [render_cycles(sc, tmp_path / f"cycles_{spp}.exr", spp, seed=seed, max_bounces=1)[..., :3]
                         for spp, seed in ((SPP, 7), (REF_SPP, 3))]
    assert _passes(kajiya, cycles, reference), _agreement(kajiya, cycles, reference)
    monkeypatch.setattr(vectors, "_normal_in", lambda compiler, ref, name="Normal": (
        _smooth_normal() if not ref.inputs[name].is_linked else compiler.input(ref, name, 'VECTOR')))
    lost = _kajiya(_stacked_scene(), tmp_path / "lost.exr")
    assert not _passes(lost, cycles, reference), _agreement(lost, cycles, reference)


@pytest.mark.parametrize("name,case,override", [
    ("ignored", "diffuse_world", {"unlinked": True}),
    ("inverted", "diffuse_world", {"scale": -1.0}),
    ("half the scale", "diffuse_world", {"scale": 0.5}),
    ("world instead of object", "diffuse_object", {"space": 'WORLD'}),
    ("world instead of object, turned", "diffuse_object_turned", {"space": 'WORLD'}),
    ("world instead of tangent", "vector_tangent", {"space": 'WORLD'}),
])
def test_negative_controls_fail(renders, tmp_path, name, case, override):
    _, cycles, reference = renders[case]
    wrong = _kajiya(_scene(case, **override), tmp_path / "wrong.exr")
    assert not _passes(wrong, cycles, reference), (name, _agreement(wrong, cycles, reference))


def test_midlevel_does_not_change_the_bump(renders, tmp_path):
    """(Height - Midlevel) Scale: Midlevel moves every tap alike, so the bump's differences cancel it (as in
    Cycles): the case rendered at Midlevel 0 equals its Midlevel 0.5 image to rounding."""
    kajiya, _, _ = renders["diffuse_world"]
    other = _kajiya(_scene("diffuse_world", midlevel=0.0), tmp_path / "midlevel.exr")
    assert np.abs(other - kajiya).max() < 1e-4 * kajiya.mean(), np.abs(other - kajiya).max()


def test_true_displacement_falls_back_to_bump_with_one_warning(kajiya):
    """Displacement Only and Displacement and Bump (Cycles moves the surface) render as Bump Only, with one warning
    naming the material and what Cycles does; Bump Only renders so without one."""
    from kajiya.addon.export import ExportReport, materials
    for method, warned in (('BUMP', False), ('DISPLACEMENT', True), ('BOTH', True)):
        bpy.ops.wm.read_homefile(use_empty=True)
        mat = _material(f"displaced_{method}", "diffuse", "DISPLACEMENT", 'WORLD', 1.0, 0.5)
        _set_method(mat, method)
        report = ExportReport()
        closure = materials.convert_material(mat, report)
        assert closure.normal is not None and "normal" in closure.textured
        relevant = [w for w in report.warnings if "displacement method" in w]
        assert len(relevant) == (1 if warned else 0), report.warnings
        if warned:
            assert f"'displaced_{method}'" in relevant[0] and "Bump Only" in relevant[0], relevant
            assert "moves the surface" in relevant[0], relevant
            assert ("Displacement Only" if method == 'DISPLACEMENT' else "Displacement and Bump") in relevant[0]


def test_no_or_constant_displacement_leaves_the_closure_as_it_was(kajiya):
    """Without a linked Displacement, or with one that does not vary (a Displacement node of constant height), the
    closure is exactly the one without it: no normal, no per-hit field (an untextured scene renders the same)."""
    from kajiya.addon.export import ExportReport, materials
    bpy.ops.wm.read_homefile(use_empty=True)
    mat = _material("flat", "diffuse", "DISPLACEMENT", 'OBJECT', 1.0, 0.5)
    tree = mat.node_tree
    disp = next(n for n in tree.nodes if n.type == 'DISPLACEMENT')
    tree.links.remove(disp.inputs["Height"].links[0])
    disp.inputs["Height"].default_value = 0.8
    report = ExportReport()
    constant = materials.convert_material(mat, report)
    out = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    tree.links.remove(out.inputs["Displacement"].links[0])
    plain = materials.convert_material(mat, ExportReport())
    for closure in (constant, plain):
        assert closure.normal is None and not closure.textured
        assert np.array_equal(closure.rgb["albedo"], plain.rgb["albedo"])
    assert not report.warnings, report.warnings

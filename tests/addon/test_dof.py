"""Depth of field through bpy against the Cycles of the same bpy: diffuse cubes before, on and behind the plane in
focus and three small emitters near the lens (their bokeh shows the aperture's shape), at f/0.2 on a 50 mm lens (a
12.5 cm lens radius: blur discs of ~10 px). Per aperture (round, 5 blades turned 0.4 rad and focused on an object,
anamorphic, orthographic 6 blades) the image mean agrees within 2 % and Kajiya is within Cycles' own noise
(TESTING.md F): relMSE(Kajiya_N, ref) <= 2 relMSE(Cycles_N, ref) + eps, on the image and on its 4 x 4 box
downsample, the blur measure (noise averages out, the blur's extent and shape stay). Negative controls: the same
comparison fails for a pinhole, a 15 % larger lens, a round lens for the pentagon, the pentagon turned by half a
side, and an anamorphic lens rendered round."""
import dataclasses
import math

import bpy
import pytest
from mathutils import Vector

from kajiya_testing import background_world, empty_scene, rel_mse, render_cycles, render_to_exr, shader_material

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

W, H = 96, 64
N, N_REF = 32, 512            # spp of the compared renders and of the Cycles reference
EPS = 1e-4
CASES = {
    "round": dict(blades=0, rotation=0.0, ratio=1.0, ortho=False, fstop=0.2),
    "pentagon": dict(blades=5, rotation=0.4, ratio=1.0, ortho=False, fstop=0.2, focus_object=True),
    "anamorphic": dict(blades=0, rotation=0.0, ratio=1.6, ortho=False, fstop=0.2),
    "orthographic": dict(blades=6, rotation=0.0, ratio=1.0, ortho=True, fstop=1.0),
}


def _material(name, kind, value):
    if kind == "diffuse":
        return shader_material(name, "ShaderNodeBsdfDiffuse", color=value)[0]
    return shader_material(name, "ShaderNodeEmission", strength=value)[0]


def _add(op, material, **kw):
    op(**kw)
    bpy.context.active_object.data.materials.append(material)


def _scene(case):
    scene = empty_scene(W, H)
    background_world(scene, 0.15, color=(1, 1, 1, 1))
    cam_data = bpy.data.cameras.new("cam")
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0.0, -5.0, 0.9), (math.radians(84), 0.0, 0.0)
    _add(bpy.ops.mesh.primitive_plane_add, _material("floor", "diffuse", (0.3, 0.3, 0.3)), size=40)
    colors = [(0.8, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.3, 0.9), (0.9, 0.8, 0.2)]
    cubes = [(-0.35, -3.5), (0.25, -3.6), (-0.6, -1.0), (0.0, -1.0), (0.6, -1.0), (-1.5, 5.0), (0.5, 5.0), (2.2, 5.0)]
    for i, (x, y) in enumerate(cubes):                  # 1.5 m, 4 m (in focus) and 10 m from the lens
        size = 0.4 if y < 0 else 1.0
        _add(bpy.ops.mesh.primitive_cube_add, _material(f"cube{i}", "diffuse", colors[i % 4]), size=size,
             location=(x, y, size / 2))
    glow = _material("glow", "emission", 8.0)
    for x, z in [(-0.3, 0.85), (0.05, 0.95), (0.35, 0.8)]:
        _add(bpy.ops.mesh.primitive_uv_sphere_add, glow, radius=0.03, segments=16, ring_count=8,
             location=(x, -3.8, z))
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.rotation_euler = 3.0, (math.radians(40), math.radians(20), 0.0)
    scene.collection.objects.link(sun)
    scene.kajiya.max_bounces = scene.cycles.max_bounces = 3
    scene.kajiya.samples, scene.kajiya.seed = N, 0

    dof = cam_data.dof
    dof.use_dof, dof.focus_distance, dof.aperture_fstop = True, 4.0, case["fstop"]
    dof.aperture_blades, dof.aperture_rotation, dof.aperture_ratio = case["blades"], case["rotation"], case["ratio"]
    if case["ortho"]:
        cam_data.type, cam_data.ortho_scale = 'ORTHO', 3.0
    if case.get("focus_object"):                        # 4 m along the view axis, 1 m to the side
        bpy.context.view_layer.update()
        m = cam.matrix_world
        target = bpy.data.objects.new("target", None)
        target.location = m.translation - 4.0 * m.col[2].to_3d() + 1.0 * m.col[0].to_3d()
        scene.collection.objects.link(target)
        dof.focus_distance, dof.focus_object = 9.0, target
    return scene


def _downsample(img, k=4):
    return img.reshape(img.shape[0] // k, k, img.shape[1] // k, k, -1).mean(axis=(1, 3))


@pytest.fixture(scope="module", params=list(CASES))
def renders(backend_module, kajiya, request, tmp_path_factory):
    """(name, Cycles reference, Cycles at N spp, Kajiya at N spp, a core renderer of the exported scene)."""
    from kajiya.addon.export import export_scene
    from kajiya.engine_core import render
    tmp = tmp_path_factory.mktemp(request.param)
    scene = _scene(CASES[request.param])
    ref = render_cycles(scene, tmp / "ref.exr", samples=N_REF, seed=1, once=(__name__, request.param))[..., :3]
    cycles = render_cycles(scene, tmp / "cycles.exr", samples=N, seed=2, once=(__name__, request.param))[..., :3]
    scene.render.engine = 'KAJIYA'
    kaj = render_to_exr(scene, tmp / "kajiya.exr")[..., :3]
    core_scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), W, H)
    settings = scene.kajiya.to_core(scene)

    def core(**changes):
        film, _ = render(core_scene, dataclasses.replace(camera, **changes), settings)
        return film.mean()[..., :3], camera
    return request.param, ref, cycles, kaj, core


def _noise_floor_report(name, ref, cycles, kaj):
    rows = []
    for label, f in (("image", lambda a: a), ("4x4 blur", _downsample)):
        floor, err = rel_mse(f(cycles), f(ref)), rel_mse(f(kaj), f(ref))
        rows.append((label, err, floor))
    text = f"{name}: mean Kajiya/Cycles {kaj.mean() / ref.mean():.4f}; " + "; ".join(
        f"{label} relMSE {err:.4g} vs Cycles_N {floor:.4g} ({err / floor:.2f}x)" for label, err, floor in rows)
    return rows, text


def test_depth_of_field_matches_cycles(renders):
    name, ref, cycles, kaj, _ = renders
    rows, text = _noise_floor_report(name, ref, cycles, kaj)
    print(text)
    assert abs(kaj.mean() / ref.mean() - 1.0) < 0.02, text
    for _label, err, floor in rows:
        assert err <= 2.0 * floor + EPS, text


def _broken(name, camera):
    """Wrong lenses the comparison must reject, per case."""
    radius = camera.aperture_radius
    variants = {"pinhole": dict(aperture_radius=0.0), "lens 15 % larger": dict(aperture_radius=1.15 * radius)}
    if name == "pentagon":
        variants = {"round lens": dict(aperture_blades=0),
                    "turned half a side": dict(aperture_rotation=camera.aperture_rotation + math.pi / 5)}
    if name == "anamorphic":
        variants = {"ratio 1": dict(aperture_ratio=1.0)}
    if name == "orthographic":
        variants = {"pinhole": dict(aperture_radius=0.0)}
    return variants


def test_negative_controls_wrong_lenses_are_caught(renders):
    """The blur measure has the power to see the lens's size and shape: each broken lens fails it."""
    name, ref, cycles, _, core = renders
    _, camera = core()
    floor = rel_mse(_downsample(cycles), _downsample(ref))
    for label, changes in _broken(name, camera).items():
        err = rel_mse(_downsample(core(**changes)[0]), _downsample(ref))
        print(f"{name}, {label}: 4x4 blur relMSE {err / floor:.2f}x Cycles_N's")
        assert err > 2.0 * floor + EPS, (name, label, err, floor)


def test_exported_lens_follows_cycles(kajiya):
    """Cycles' reading of the DOF settings (blender/camera.cpp): radius = lens[mm] 1e-3 / (2 f-stop), or
    1 / (2 f-stop) m for an orthographic camera; a Focus Object (or an armature's Focus Bone) is focused at its depth
    along the view axis, not at its distance; Depth of Field off is a pinhole."""
    from kajiya.addon.export.camera import export_camera
    scene = _scene(dict(CASES["pentagon"], ratio=1.3))
    cam = scene.camera
    depsgraph = bpy.context.evaluated_depsgraph_get()
    core = export_camera(scene, depsgraph, W, H)
    assert core.aperture_radius == pytest.approx(50e-3 / (2 * 0.2), rel=1e-6)
    assert core.focus_distance == pytest.approx(4.0, rel=1e-5)           # not sqrt(17): depth along the axis
    assert (core.aperture_blades, core.aperture_rotation, core.aperture_ratio) == pytest.approx((5, 0.4, 1.3))

    arm = bpy.data.objects.new("rig", bpy.data.armatures.new("rig"))
    scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode='EDIT')
    bone = arm.data.edit_bones.new("head")
    bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 0.5)
    bpy.ops.object.mode_set(mode='OBJECT')
    arm.location = (0.3, 1.0, 0.2)
    arm.pose.bones["head"].location = (0.0, 0.5, 0.0)     # bone y is world +z here: head at rig + (0, 0, 0.5)
    cam.data.dof.focus_object, cam.data.dof.focus_subtarget = arm, "head"
    bpy.context.view_layer.update()
    head = Vector((0.3, 1.0, 0.7))
    expected = abs(cam.matrix_world.col[2].to_3d().normalized().dot(cam.matrix_world.translation - head))
    assert export_camera(scene, bpy.context.evaluated_depsgraph_get(), W, H).focus_distance == pytest.approx(
        expected, rel=1e-5)

    cam.data.type, cam.data.dof.aperture_fstop = 'ORTHO', 2.0
    assert export_camera(scene, bpy.context.evaluated_depsgraph_get(), W, H).aperture_radius == pytest.approx(0.25)
    cam.data.dof.use_dof = False
    assert not export_camera(scene, bpy.context.evaluated_depsgraph_get(), W, H).has_dof


def test_depth_of_field_panels_are_shown_for_kajiya(kajiya):
    for name in ("DATA_PT_camera_dof", "DATA_PT_camera_dof_aperture"):
        assert 'KAJIYA' in getattr(bpy.types, name).COMPAT_ENGINES, name

"""Panoramic cameras through bpy against the Cycles of the same bpy: a camera turned off the axes inside a ring of
coloured emitters and diffuse boxes over a floor, under a dim world (no sun: a mirror ball sees its tiny disc, a
firefly no 512-spp reference resolves), with emitters above and below so the poles carry detail. Per projection
(equirectangular with an off-centre latitude/longitude range and a shift, the equidistant fisheye on a non-square
frame (an ellipse), the equisolid fisheye (its sensor fitted to the frame), the mirror ball, the cubemap face, the
polynomial fisheye, on Blenders that have it central cylindrical, and depth of field on an equirectangular and a
mirror-ball camera) the image mean agrees within 2 % and Kajiya is within Cycles' own noise (TESTING.md F):
relMSE(Kajiya_N, ref) <= 2 relMSE(Cycles_N, ref) + eps. Negative controls: a mirrored longitude, latitude upside
down, a 10 % wider equidistant fisheye, a 10 % longer equisolid lens, a mirror ball seen from behind, a pinhole for
the lenses and a round lens for the anamorphic one fail the same comparison; an unknown camera type is an error
naming the types that work."""
import dataclasses
import math

import bpy
import numpy as np
import pytest

from kajiya_testing import background_world, empty_scene, rel_mse, render_cycles, render_to_exr, shader_material

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

N, N_REF = 32, 512            # spp of the compared renders and of the Cycles reference
EPS = 1e-4
CASES = {
    "equirectangular": dict(type="EQUIRECTANGULAR", size=(96, 48), latitude=(-70, 80), longitude=(-150, 120),
                            shift=(0.05, -0.03)),
    "fisheye_equidistant": dict(type="FISHEYE_EQUIDISTANT", size=(48, 36), fov=200),
    "fisheye_equisolid": dict(type="FISHEYE_EQUISOLID", size=(48, 36), fov=180, lens=9.0),
    "mirrorball": dict(type="MIRRORBALL", size=(40, 40)),
    "cubemap_face": dict(type="EQUIANGULAR_CUBEMAP_FACE", size=(40, 40)),
    "fisheye_polynomial": dict(type="FISHEYE_LENS_POLYNOMIAL", size=(48, 36), fov=190),
    "central_cylindrical": dict(type="CENTRAL_CYLINDRICAL", size=(64, 32)),
    "equirectangular_dof": dict(type="EQUIRECTANGULAR", size=(96, 48), dof=dict(fstop=0.1, focus=0.6, ratio=1.6)),
    "mirrorball_dof": dict(type="MIRRORBALL", size=(48, 48), dof=dict(fstop=0.1, focus=0.6, blades=5, rotation=0.4)),
}
PANORAMA_TYPES = [i.identifier for i in bpy.types.Camera.bl_rna.properties["panorama_type"].enum_items]


def _material(name, kind, value):
    shader = "ShaderNodeBsdfDiffuse" if kind == "diffuse" else "ShaderNodeEmission"
    return shader_material(name, shader, color=value, strength=2.0 if kind == "emission" else None)[0]


def _add(op, material, **kw):
    op(**kw)
    bpy.context.active_object.data.materials.append(material)


def _scene(case):
    scene = empty_scene(*case["size"])
    background_world(scene, 0.3, color=(0.6, 0.7, 1, 1))
    cam_data = bpy.data.cameras.new("cam")
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location, cam.rotation_euler = (0.3, -0.2, 1.2), (math.radians(78), math.radians(8), math.radians(25))
    cam_data.type, cam_data.panorama_type = 'PANO', case["type"]
    cam_data.clip_start = 0.05
    if "latitude" in case:
        cam_data.latitude_min, cam_data.latitude_max = (math.radians(a) for a in case["latitude"])
        cam_data.longitude_min, cam_data.longitude_max = (math.radians(a) for a in case["longitude"])
    if "fov" in case:
        cam_data.fisheye_fov = math.radians(case["fov"])
    if "lens" in case:
        cam_data.fisheye_lens = case["lens"]
    cam_data.shift_x, cam_data.shift_y = case.get("shift", (0.0, 0.0))
    if "dof" in case:                     # 50 mm at f/0.1: a 25 cm lens focused at 0.6 m, the ring ~20 deg wide
        dof, lens = cam_data.dof, case["dof"]
        dof.use_dof, dof.aperture_fstop, dof.focus_distance = True, lens["fstop"], lens["focus"]
        dof.aperture_ratio, dof.aperture_blades = lens.get("ratio", 1.0), lens.get("blades", 0)
        dof.aperture_rotation = lens.get("rotation", 0.0)
    _add(bpy.ops.mesh.primitive_plane_add, _material("floor", "diffuse", (0.4, 0.4, 0.4)), size=30)
    colors = [(0.9, 0.2, 0.2), (0.2, 0.9, 0.2), (0.2, 0.3, 0.9), (0.9, 0.8, 0.2), (0.8, 0.3, 0.9), (0.2, 0.9, 0.9)]
    for i in range(6):                                   # a ring around the camera, alternately emissive and diffuse
        a = 2 * math.pi * i / 6 + 0.3
        kind = "emission" if i % 2 == 0 else "diffuse"
        _add(bpy.ops.mesh.primitive_cube_add, _material(f"cube{i}", kind, colors[i]), size=0.8 + 0.15 * i,
             location=(3.0 * math.cos(a), 3.0 * math.sin(a), 0.4 + 0.3 * i))
    _add(bpy.ops.mesh.primitive_uv_sphere_add, _material("zenith", "emission", (1.0, 0.6, 0.3)), radius=0.6,
         segments=16, ring_count=8, location=(0.6, 0.2, 4.0))
    _add(bpy.ops.mesh.primitive_cube_add, _material("nadir", "diffuse", (0.9, 0.9, 0.9)), size=0.5,
         location=(0.5, -0.6, 0.1))
    scene.kajiya.max_bounces = scene.cycles.max_bounces = 2
    scene.kajiya.samples, scene.kajiya.seed = N, 0
    return scene


def _available(name):
    return CASES[name]["type"] in PANORAMA_TYPES


@pytest.fixture(scope="module", params=[c for c in CASES if _available(c)])
def renders(backend_module, kajiya, request, tmp_path_factory):
    """(name, Cycles reference, Cycles at N spp, Kajiya at N spp, a core renderer of the exported scene)."""
    from kajiya.addon.export import export_scene
    from kajiya.engine_core import render
    tmp = tmp_path_factory.mktemp(request.param)
    case = CASES[request.param]
    scene = _scene(case)
    ref = render_cycles(scene, tmp / "ref.exr", samples=N_REF, seed=1, once=(__name__, request.param))[..., :3]
    cycles = render_cycles(scene, tmp / "cycles.exr", samples=N, seed=2, once=(__name__, request.param))[..., :3]
    scene.render.engine = 'KAJIYA'
    kaj = render_to_exr(scene, tmp / "kajiya.exr")[..., :3]
    core_scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), *case["size"])
    settings = scene.kajiya.to_core(scene)

    def core(**changes):
        film, _ = render(core_scene, dataclasses.replace(camera, **changes), settings)
        return film.mean()[..., :3]
    return request.param, ref, cycles, kaj, core, camera


def test_panorama_matches_cycles(renders):
    name, ref, cycles, kaj, _, _ = renders
    floor, err = rel_mse(cycles, ref), rel_mse(kaj, ref)
    text = (f"{name}: mean Kajiya/Cycles {kaj.mean() / ref.mean():.4f}; relMSE {err:.4g} vs Cycles_N {floor:.4g} "
            f"({err / floor:.2f}x)")
    print(text)
    assert abs(kaj.mean() / ref.mean() - 1.0) < 0.02, text
    assert err <= 2.0 * floor + EPS, text


def _broken(name, camera):
    """Wrong projections the comparison must reject, per case."""
    if name == "equirectangular":
        lo, hi = camera.longitude_range
        return {"mirrored longitude": dict(longitude_range=(-hi, -lo)),
                "latitude upside down": dict(latitude_range=camera.latitude_range[::-1])}
    if name.startswith("fisheye") and name != "fisheye_polynomial":
        return {"fov 10 % wider": dict(fisheye_fov=1.1 * camera.fisheye_fov),
                "lens 10 % longer": dict(fisheye_lens=1.1 * camera.fisheye_lens)}
    if name == "equirectangular_dof":
        return {"pinhole": dict(aperture_radius=0.0), "ratio 1": dict(aperture_ratio=1.0)}
    if name == "mirrorball_dof":
        return {"pinhole": dict(aperture_radius=0.0)}
    if name == "mirrorball":
        return {"seen from behind": dict(world_from_camera=camera.world_from_camera @ np.diag([-1.0, 1, -1, 1]))}
    return {}


def test_negative_controls_wrong_projections_are_caught(renders):
    name, ref, cycles, _, core, camera = renders
    floor = rel_mse(cycles, ref)
    for label, changes in _broken(name, camera).items():
        if name == "fisheye_equidistant" and "lens" in label or name == "fisheye_equisolid" and "fov" in label:
            continue                     # the equidistant fisheye has no lens; the equisolid's fov only crops
        err = rel_mse(core(**changes), ref)
        print(f"{name}, {label}: relMSE {err / floor:.1f}x Cycles_N's")
        assert err > 2.0 * floor + EPS, (name, label, err, floor)


def test_exported_panorama_follows_blender(kajiya):
    """The panorama's settings as Cycles reads them: radians, the shift as an offset of the unit square, the
    equisolid's sensor fitted to the frame (Sensor Fit, pixel aspect)."""
    from kajiya.addon.export.camera import export_camera
    case = CASES["equirectangular"]
    scene = _scene(case)
    cam = scene.camera.data
    core = export_camera(scene, bpy.context.evaluated_depsgraph_get(), *case["size"])
    assert core.panorama == "EQUIRECTANGULAR"
    assert core.latitude_range == pytest.approx(tuple(math.radians(a) for a in case["latitude"]))
    assert core.longitude_range == pytest.approx(tuple(math.radians(a) for a in case["longitude"]))
    assert core.frame == pytest.approx((0.05, 1.05, -0.03, 0.97))
    cam.panorama_type, cam.sensor_width, cam.sensor_height = 'FISHEYE_EQUISOLID', 30.0, 20.0
    for fit, size, aspect, sensor in [('AUTO', (60, 30), (1, 1), (30, 15)), ('AUTO', (30, 60), (1, 1), (15, 30)),
                                      ('VERTICAL', (60, 30), (1, 1), (40, 20)),
                                      ('HORIZONTAL', (60, 30), (1, 2), (30, 30))]:
        cam.sensor_fit = fit
        scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = aspect
        core = export_camera(scene, bpy.context.evaluated_depsgraph_get(), *size)
        assert core.sensor == pytest.approx(sensor), (fit, size, aspect)
    cam.dof.use_dof, cam.dof.aperture_fstop, cam.lens = True, 2.0, 40.0
    assert export_camera(scene, bpy.context.evaluated_depsgraph_get(), 60, 30).aperture_radius == pytest.approx(0.01)


def test_unsupported_camera_type_is_a_clear_error(kajiya):
    from kajiya.addon.export.camera import export_camera
    scene = _scene(CASES["equirectangular"])
    if 'CUSTOM' not in [i.identifier for i in bpy.types.Camera.bl_rna.properties["type"].enum_items]:
        pytest.skip("no custom (OSL) cameras before Blender 5.0")
    scene.camera.data.type = 'CUSTOM'
    with pytest.raises(ValueError, match="CUSTOM is not supported.*panoramic"):
        export_camera(scene, bpy.context.evaluated_depsgraph_get(), 64, 32)


def test_panorama_settings_are_shown_for_kajiya(kajiya):
    assert 'KAJIYA' in bpy.types.DATA_PT_lens.COMPAT_ENGINES
    panel = bpy.types.KAJIYA_DATA_PT_panorama
    assert panel.bl_parent_id == "DATA_PT_lens"

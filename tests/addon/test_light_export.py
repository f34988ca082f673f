"""The light exporter against values computed by hand from the Blender properties (Cycles' units), in world space;
the core's prepare() rebases the lights to the camera."""
import math

import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix


@pytest.fixture
def empty_scene(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


def _light(scene, kind, name=None, location=(1.0, 2.0, 3.0), rotation=(0.3, -0.2, 0.7), scale=(1, 1, 1), **props):
    data = bpy.data.lights.new(name or kind, kind)
    for key, value in props.items():
        setattr(data, key, value)
    obj = bpy.data.objects.new(name or kind, data)
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    scene.collection.objects.link(obj)
    return obj


def _export(kajiya):
    from kajiya.addon.export import ExportReport
    from kajiya.addon.export.lights import export_lights
    report = ExportReport()
    lights = export_lights(bpy.context.evaluated_depsgraph_get(), report)
    return lights, report


def _rot(rotation):
    return np.array(Euler(rotation).to_matrix(), np.float64)


def test_point_light_units_and_transform(empty_scene, kajiya):
    _light(empty_scene, 'POINT', energy=100.0, color=(1.0, 0.5, 0.25), shadow_soft_size=0.0)
    lights, report = _export(kajiya)
    assert len(lights) == 1 and not report.warnings
    assert lights.kind[0] == 0 and lights.is_delta[0]
    assert np.allclose(lights.position[0], np.array([1.0, 2.0, 3.0]))                     # world space
    assert np.allclose(lights.Le[0], 100.0 * np.array([1.0, 0.5, 0.25]) / (4 * math.pi))   # I = P / 4pi
    assert np.allclose(lights.frame[0], _rot((0.3, -0.2, 0.7)), atol=1e-6)
    assert lights.power[0] == pytest.approx(100.0 * (0.2126 + 0.7152 * 0.5 + 0.0722 * 0.25), rel=1e-6)


def test_point_light_irradiance_by_hand(empty_scene, kajiya):
    from kajiya.engine_core.lights import analytic
    _light(empty_scene, 'POINT', location=(0.0, 0.0, 2.0), energy=50.0, shadow_soft_size=0.0)
    lights, _ = _export(kajiya)
    p = np.array([[1.0, 0.0, 0.0]])                            # a floor point, in world space as the lights
    s = analytic.sample_li(lights, np.zeros(1, int), p, np.zeros((1, 2)))
    E = s.Li[0, 0] * s.wi[0, 2]
    d2, cos = 5.0, 2.0 / math.sqrt(5.0)
    assert E == pytest.approx(50.0 / (4 * math.pi) * cos / d2, rel=1e-6)


def test_sphere_and_soft_falloff_radius(empty_scene, kajiya):
    _light(empty_scene, 'POINT', name="sphere", energy=20.0, shadow_soft_size=0.1, use_soft_falloff=False,
           scale=(3, 3, 3))
    _light(empty_scene, 'SPOT', name="soft", energy=20.0, shadow_soft_size=0.2)
    lights, _ = _export(kajiya)
    by_name = {n: i for i, n in enumerate(lights.names)}
    i, j = by_name["sphere"], by_name["soft"]
    assert lights.radius[i] == pytest.approx(0.1) and not lights.soft_falloff[i]     # object scale ignored
    assert np.allclose(lights.Le[i], 20.0 / (4 * math.pi ** 2 * 0.01), rtol=1e-6)    # L = P / (4 pi^2 r^2)
    assert lights.radius[j] == pytest.approx(0.2) and lights.soft_falloff[j]          # Blender's default
    assert np.allclose(lights.Le[j], 20.0 / (4 * math.pi ** 2 * 0.04), rtol=1e-6)


def test_spot_cone_and_direction(empty_scene, kajiya):
    rot = (0.4, 0.1, -0.3)
    _light(empty_scene, 'SPOT', rotation=rot, energy=30.0, spot_size=1.0, spot_blend=0.25)
    lights, _ = _export(kajiya)
    assert lights.kind[0] == 1
    assert np.allclose(lights.emission_dir[0], -_rot(rot)[:, 2], atol=1e-6)           # Blender: local -Z
    assert lights.spot_cos_half[0] == pytest.approx(math.cos(0.5), rel=1e-6)          # spot_size = full angle
    assert lights.spot_smooth[0] == pytest.approx(1 / ((1 - math.cos(0.5)) * 0.25), rel=1e-5)
    assert np.allclose(lights.Le[0], 30.0 / (4 * math.pi), rtol=1e-6)                 # a masked point light


def test_sun_strength_and_angle(empty_scene, kajiya):
    rot = (0.5, 0.0, 1.0)
    _light(empty_scene, 'SUN', name="wide", rotation=rot, energy=3.0, angle=math.radians(10.0))
    _light(empty_scene, 'SUN', name="sharp", rotation=rot, energy=3.0, angle=0.0)
    lights, _ = _export(kajiya)
    by_name = {n: i for i, n in enumerate(lights.names)}
    i, j = by_name["wide"], by_name["sharp"]
    half = math.radians(5.0)
    assert lights.sun_half_angle[i] == pytest.approx(half, rel=1e-6)
    assert np.allclose(lights.Le[i], 3.0 / (math.pi * math.sin(half) ** 2), rtol=1e-5)   # radiance of the disk
    assert np.allclose(lights.Le[j], 3.0) and lights.is_delta[j]                          # irradiance W/m^2
    assert np.allclose(lights.frame[i][:, 2], _rot(rot)[:, 2], atol=1e-6)                 # toward the sun


@pytest.mark.parametrize("shape, area", [('SQUARE', 0.4 * 2 * 0.4 * 0.5), ('RECTANGLE', 0.4 * 2 * 0.3 * 0.5),
                                         ('DISK', math.pi / 4 * 0.4 * 2 * 0.4 * 0.5),
                                         ('ELLIPSE', math.pi / 4 * 0.4 * 2 * 0.3 * 0.5)])
def test_area_light_shapes_with_scale(empty_scene, kajiya, shape, area):
    _light(empty_scene, 'AREA', energy=40.0, shape=shape, size=0.4, size_y=0.3, scale=(2.0, 0.5, 1.0),
           spread=math.radians(90))
    lights, report = _export(kajiya)
    assert not report.warnings
    assert lights.area[0] == pytest.approx(area, rel=1e-6)
    assert np.allclose(lights.Le[0], 40.0 / (math.pi * area), rtol=1e-6)              # L = P / (pi A)
    assert lights.spread[0] == pytest.approx(math.radians(90), rel=1e-6)
    assert np.allclose(lights.emission_dir[0], -_rot((0.3, -0.2, 0.7))[:, 2], atol=1e-6)


def test_exposure_temperature_and_normalize(empty_scene, kajiya):
    # Light.exposure and the blackbody Temperature arrived after 4.2 LTS (there the power is color x energy)
    props = bpy.types.AreaLight.bl_rna.properties
    extra = {"exposure": 1.5} if "exposure" in props else {}
    if "use_temperature" in props:
        extra.update(use_temperature=True, temperature=3000.0)
    if "normalize" in props:
        extra.update(normalize=False)
    obj = _light(empty_scene, 'AREA', energy=10.0, size=0.5, color=(0.5, 1.0, 1.0), **extra)
    lights, _ = _export(kajiya)
    temp = np.array(tuple(obj.data.temperature_color)) if "use_temperature" in extra else np.ones(3)
    area = 1.0 if "normalize" in extra else 0.5 ** 2             # normalize off: L = P / pi, on: P / (pi A)
    expected = np.array([0.5, 1.0, 1.0]) * temp * 10.0 * 2 ** extra.get("exposure", 0.0) / (math.pi * area)
    assert np.allclose(lights.Le[0], expected, rtol=1e-6)
    if "use_temperature" in extra:
        assert not np.allclose(temp, 1.0)


def test_emission_node_scales_the_light(empty_scene, kajiya):
    compat = kajiya.addon.compat
    obj = _light(empty_scene, 'POINT', energy=10.0)
    tree = compat.ensure_node_tree(obj.data)
    emission = next(n for n in tree.nodes if n.type == 'EMISSION')
    emission.inputs["Strength"].default_value = 2.0
    emission.inputs["Color"].default_value = (1.0, 0.5, 1.0, 1.0)
    lights, _ = _export(kajiya)
    assert np.allclose(lights.Le[0], 10.0 * 2.0 * np.array([1.0, 0.5, 1.0]) / (4 * math.pi), rtol=1e-6)
    # Up to 5.1 switching Use Nodes off keeps the tree but Cycles ignores it; from 5.2 (Light.use_nodes deprecated)
    # the tree counts, and the exporter does not read the deprecated flag there.
    if not compat.LIGHT_USE_NODES_DEPRECATED:
        obj.data.use_nodes = False
        lights, _ = _export(kajiya)
        assert np.allclose(lights.Le[0], 10.0 / (4 * math.pi), rtol=1e-6)


def test_light_export_reads_no_deprecated_property(empty_scene, kajiya, monkeypatch):
    """On 5.2+ the exporter must not touch Light.use_nodes ("removed in 6.0"): a light without it still exports."""
    compat = kajiya.addon.compat
    if not compat.LIGHT_USE_NODES_DEPRECATED:
        pytest.skip("Light.use_nodes is current before Blender 5.2")
    import warnings
    obj = _light(empty_scene, 'POINT', energy=10.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lights, _ = _export(kajiya)
    assert not [w for w in caught if "use_nodes" in str(w.message)], [str(w.message) for w in caught]
    assert np.allclose(lights.Le[0], 10.0 / (4 * math.pi), rtol=1e-6)
    with warnings.catch_warnings(record=True) as caught:          # the check has power: a read is caught
        warnings.simplefilter("always")
        assert obj.data.use_nodes
    assert [w for w in caught if "use_nodes" in str(w.message)]


def test_zero_negative_and_sizeless_lights_are_skipped_with_one_warning_each(empty_scene, kajiya):
    _light(empty_scene, 'POINT', name="zero", energy=0.0)
    _light(empty_scene, 'SPOT', name="negative", energy=-5.0)
    _light(empty_scene, 'SUN', name="black", energy=1.0, color=(0.0, 0.0, 0.0))
    _light(empty_scene, 'AREA', name="flat", energy=5.0, size=0.0)
    portal = _light(empty_scene, 'AREA', name="portal", energy=5.0)
    portal.data.cycles.is_portal = True
    _light(empty_scene, 'POINT', name="ok", energy=1.0)
    lights, report = _export(kajiya)
    assert lights.names == ["ok"]
    assert len(report.warnings) == 4
    for name in ("zero", "negative", "black", "flat"):
        assert sum(f"'{name}'" in w for w in report.warnings) == 1


def test_instanced_lights_and_visibility(empty_scene, kajiya):
    collection = bpy.data.collections.new("Lamps")
    data = bpy.data.lights.new("lamp", 'POINT')
    data.energy = 10.0
    lamp = bpy.data.objects.new("lamp", data)
    lamp.location = (0.0, 0.0, 1.0)
    lamp.visible_camera = False
    collection.objects.link(lamp)
    offsets = [(2.0, 0.0, 0.0), (-3.0, 1.0, 0.5)]
    for k, offset in enumerate(offsets):
        empty = bpy.data.objects.new(f"inst{k}", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = collection
        empty.location = offset
        empty.rotation_euler = (0.0, 0.0, 0.5 * k)
        empty_scene.collection.objects.link(empty)
    lights, _ = _export(kajiya)
    assert len(lights) == 2
    expected = []
    for k, offset in enumerate(offsets):
        m = Matrix.Translation(offset) @ Euler((0.0, 0.0, 0.5 * k)).to_matrix().to_4x4()
        expected.append(np.array(m @ lamp.location))
    assert np.allclose(np.sort(lights.position, axis=0), np.sort(np.array(expected), axis=0), atol=1e-6)
    assert not lights.visible_camera.any() and lights.use_mis.all() and lights.cast_shadow.all()


def test_thousand_lights_export(empty_scene, kajiya):
    for k in range(1000):
        _light(empty_scene, 'POINT', name=f"p{k}", location=(k * 0.01, 0.0, 1.0), energy=1.0 + k)
    lights, report = _export(kajiya)
    assert len(lights) == 1000 and not report.warnings
    assert np.allclose(np.sort(lights.Le[:, 0]), (1.0 + np.arange(1000)) / (4 * math.pi), rtol=1e-6)


def test_prepare_rebases_world_space_lights_to_the_camera(empty_scene, kajiya):
    # the add-on exports world positions; the core subtracts the accelerator's origin (the camera) in float64, the
    # same subtraction the add-on made before (images bit for bit unchanged)
    from kajiya.addon.export import export_scene
    from kajiya.engine_core.render import prepare
    _light(empty_scene, 'POINT', location=(1.25, -2.5, 3.0), energy=10.0)
    _light(empty_scene, 'AREA', location=(-0.75, 0.5, 2.0), energy=10.0)
    bpy.ops.mesh.primitive_plane_add(size=4.0)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.location = (0.5, -1.0, 7.25)
    empty_scene.collection.objects.link(cam)
    empty_scene.camera = cam
    core_scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), 8, 8)
    world = np.array(sorted(map(tuple, core_scene.lights.position)))
    assert np.array_equal(world, [(-0.75, 0.5, 2.0), (1.25, -2.5, 3.0)])
    rebased = prepare(core_scene, camera).lights.lights.position
    assert np.array_equal(rebased, core_scene.lights.position - np.asarray(camera.position, np.float64))
    assert not np.array_equal(rebased, core_scene.lights.position)

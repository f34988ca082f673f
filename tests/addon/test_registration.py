"""Registering the add-on: the engine, its settings, its panels, and a clean unregister."""
import importlib

import bpy


def _engines():
    """Render engines Blender accepts: each assignment to scene.render.engine is checked against the live enum."""
    accepted = set()
    scene = bpy.context.scene
    old = scene.render.engine
    for name in ("KAJIYA", "CYCLES", "BLENDER_EEVEE"):
        try:
            scene.render.engine = name
            accepted.add(name)
        except TypeError:
            pass
    scene.render.engine = old
    return accepted


def _panels_with(engine):
    return {p.__name__ for p in bpy.types.Panel.__subclasses__()
            if p.is_registered and engine in getattr(p, "COMPAT_ENGINES", ())}


def test_engine_registered(kajiya):
    assert {"KAJIYA", "CYCLES"} <= _engines()
    cls = next(c for c in bpy.types.RenderEngine.__subclasses__() if getattr(c, "bl_idname", None) == "KAJIYA")
    assert cls.bl_label == "Kajiya"
    assert cls.bl_use_shading_nodes_custom is False
    assert cls.bl_use_postprocess is True and cls.bl_use_eevee_viewport is True
    bpy.context.scene.render.engine = 'KAJIYA'
    assert bpy.context.scene.render.engine == 'KAJIYA'


def test_settings_mirror_cycles(kajiya):
    bpy.ops.wm.read_homefile(use_empty=True)            # defaults, whatever earlier tests loaded
    s = bpy.context.scene.kajiya
    assert s.samples == 64 and s.seed == 0 and s.time_limit == 0.0
    assert s.max_bounces == bpy.context.scene.cycles.max_bounces     # same default meaning as Cycles
    core = s.to_core(bpy.context.scene)
    assert core.samples == 64 and core.threads >= 1


def test_panels_opened_to_kajiya(kajiya):
    panels = _panels_with("KAJIYA")
    for name in ("KAJIYA_RENDER_PT_sampling", "KAJIYA_RENDER_PT_light_paths", "KAJIYA_VIEWLAYER_PT_passes",
                 "DATA_PT_camera", "DATA_PT_light",
                 "EEVEE_MATERIAL_PT_surface", "EEVEE_MATERIAL_PT_context_material", "EEVEE_WORLD_PT_surface",
                 "RENDER_PT_format", "RENDER_PT_color_management"):
        assert name in panels, name
    flagged = {p.__name__ for p in bpy.types.Panel.__subclasses__()
               if p.is_registered and 'BLENDER_RENDER' in getattr(p, "COMPAT_ENGINES", ())}
    assert len(flagged) > 200
    assert flagged <= panels


def test_unregister_then_register_again(kajiya):
    kernels = importlib.import_module(kajiya.__name__ + ".engine_core.kernels")
    compiled, _ = kernels.load()
    if compiled is not None:                     # a render's idle wave memory, which unregistering lets go of
        with compiled.workspace():
            pass
        assert compiled._IDLE
    kajiya.unregister()
    try:
        assert "KAJIYA" not in _engines()
        assert not hasattr(bpy.types.Scene, "kajiya")
        assert not _panels_with("KAJIYA")
        assert compiled is None or compiled._IDLE == []
    finally:
        kajiya.register()
    assert "KAJIYA" in _engines() and hasattr(bpy.types.Scene, "kajiya")


def test_settings_reach_the_core(kajiya):
    s = bpy.context.scene.kajiya
    s.estimator, s.sampling_pattern, s.light_samples, s.max_bounces = 'WHITTED', 'INDEPENDENT', 3, 5
    try:
        core = s.to_core(bpy.context.scene)
        assert (core.estimator, core.stratified, core.light_samples, core.max_bounces) == ('WHITTED', False, 3, 5)
    finally:
        for prop in ("estimator", "sampling_pattern", "light_samples", "max_bounces"):
            s.property_unset(prop)


class _Layout:
    """Stands in for a UI layout headless (panels never draw without a window): records every prop() call."""

    def __init__(self, calls):
        self.calls = calls

    def prop(self, data, name, **_):
        self.calls.append((data, name))

    def __getattr__(self, name):                  # column(), row(), separator(), label() ...: a sub-layout
        return lambda *args, **kw: _Layout(self.calls)


def test_every_panel_draws_existing_properties(kajiya):
    """Each Kajiya panel's draw, draw_header and draw_header_preset run, and every property they show exists."""
    import types
    from kajiya.addon import ui
    context = types.SimpleNamespace(scene=bpy.context.scene, view_layer=bpy.context.view_layer, engine="KAJIYA")
    panels = [c for c in vars(ui).values() if isinstance(c, type) and issubclass(c, ui.KajiyaButtonsPanel)
              and c is not ui.KajiyaButtonsPanel]
    assert len(panels) >= 4
    for panel in panels:
        for method in ("draw", "draw_header", "draw_header_preset"):
            if method in vars(panel):
                calls = []
                fake = ui.KajiyaButtonsPanel()
                fake.layout = _Layout(calls)
                getattr(panel, method)(fake, context)
                missing = [(panel.__name__, name) for data, name in calls if not hasattr(data, name)]
                assert not missing, missing
                assert method != "draw" or calls, panel.__name__


def test_missing_bundled_wheel_gives_a_clear_error(kajiya):
    """A Blender whose Python has none of the bundled wheels (e.g. a newer Python) must say so, not just
    'No module named embreex'."""
    from kajiya.addon import engine
    message = engine._missing_dependency(ModuleNotFoundError("No module named 'embreex'", name="embreex"))
    assert "embreex" in message and "3.11 and 3.13" in message
    assert "Python {}.{}".format(*__import__("sys").version_info[:2]) in message

"""Render Properties panels for Kajiya, and Blender's engine-agnostic panels opened to it (Cycles' get_panels())."""
import bpy

ENGINE = 'KAJIYA'

# Built-in panels not flagged 'BLENDER_RENDER' that Kajiya needs: materials, world and the material preview.
_EXTRA_PANELS = (
    "EEVEE_MATERIAL_PT_context_material",
    "EEVEE_MATERIAL_PT_surface",
    "MATERIAL_PT_preview",
    "EEVEE_WORLD_PT_surface",
)


class KajiyaButtonsPanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class KAJIYA_RENDER_PT_sampling(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Sampling"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.kajiya
        col = layout.column(align=True)
        col.prop(settings, "samples")
        col.prop(settings, "time_limit")
        layout.prop(settings, "seed")
        layout.prop(settings, "sampling_pattern")
        layout.prop(settings, "light_samples")


class KAJIYA_RENDER_PT_light_paths(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Light Paths"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(context.scene.kajiya, "estimator")
        layout.prop(context.scene.kajiya, "max_bounces", text="Total")


classes = (KAJIYA_RENDER_PT_sampling, KAJIYA_RENDER_PT_light_paths)


def get_panels():
    """Built-in panels Kajiya shares: every one flagged 'BLENDER_RENDER', plus the few listed above."""
    panels = []
    for panel in bpy.types.Panel.__subclasses__():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is None:
            continue
        if 'BLENDER_RENDER' in engines or panel.__name__ in _EXTRA_PANELS:
            panels.append(panel)
    return panels


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    for panel in get_panels():
        panel.COMPAT_ENGINES.add(ENGINE)


def unregister():
    for panel in get_panels():
        panel.COMPAT_ENGINES.discard(ENGINE)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)

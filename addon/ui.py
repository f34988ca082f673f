"""Render Properties panels for Kajiya, and Blender's engine-agnostic panels opened to it (Cycles' get_panels())."""
import bpy

ENGINE = 'KAJIYA'

# Built-in panels not flagged 'BLENDER_RENDER' that Kajiya needs: materials, world, the material preview, and the
# camera's depth of field.
_EXTRA_PANELS = (
    "EEVEE_MATERIAL_PT_context_material",
    "EEVEE_MATERIAL_PT_surface",
    "MATERIAL_PT_preview",
    "EEVEE_WORLD_PT_surface",
    "DATA_PT_camera_dof",
    "DATA_PT_camera_dof_aperture",
)


class KajiyaButtonsPanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self):
        """The panel's layout with labels left of their fields, as Cycles draws its properties."""
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        return layout

    @staticmethod
    def aligned(layout, settings, *names, active=True, **texts):
        """An aligned column of ``settings``' properties ``names`` (a name's label replaced by texts[name])."""
        col = layout.column(align=True)
        col.active = active
        for name in names:
            if name in texts:
                col.prop(settings, name, text=texts[name])
            else:
                col.prop(settings, name)
        return col


class KAJIYA_RENDER_PT_sampling(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Sampling"

    def draw_header_preset(self, context):
        # where Cycles puts its sampling presets; the items' tooltips quote their measured time and error
        self.layout.prop(context.scene.kajiya, "preset", text="")

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.kajiya
        self.aligned(layout, settings, "samples", "time_limit", "noise_threshold",
                     samples="Max Samples" if settings.use_adaptive_sampling else "Samples")
        layout.prop(settings, "seed")
        layout.prop(settings, "sampling_pattern")
        layout.prop(settings, "light_samples")


class KAJIYA_RENDER_PT_sampling_adaptive(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Adaptive Sampling"
    bl_parent_id = "KAJIYA_RENDER_PT_sampling"

    def draw_header(self, context):
        self.layout.prop(context.scene.kajiya, "use_adaptive_sampling", text="")

    def draw(self, context):
        settings = context.scene.kajiya
        self.aligned(self.split_layout(), settings, "adaptive_threshold", "adaptive_min_samples",
                     active=settings.use_adaptive_sampling)


class KAJIYA_RENDER_PT_light_paths(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Light Paths"

    def draw(self, context):
        layout = self.split_layout()
        layout.prop(context.scene.kajiya, "estimator")
        layout.prop(context.scene.kajiya, "max_bounces", text="Total")
        self.aligned(layout, context.scene.kajiya, "sample_clamp_direct", "sample_clamp_indirect")


class KAJIYA_RENDER_PT_performance(KajiyaButtonsPanel, bpy.types.Panel):
    """Threads (Blender's, as Cycles draws them) and the backend that shades the paths."""
    bl_label = "Performance"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.split_layout()
        rd = context.scene.render
        col = layout.column()
        col.prop(rd, "threads_mode")
        sub = col.column(align=True)
        sub.enabled = rd.threads_mode == 'FIXED'
        sub.prop(rd, "threads")
        layout.prop(context.scene.kajiya, "backend")


class KAJIYA_VIEWLAYER_PT_passes(KajiyaButtonsPanel, bpy.types.Panel):
    bl_label = "Passes"
    bl_context = "view_layer"

    def draw(self, context):
        from .passes import BLENDER_PASSES
        layout = self.split_layout()
        view_layer = context.view_layer
        col = layout.column(heading="Data", align=True)
        for spec in BLENDER_PASSES:
            col.prop(view_layer, spec.toggle, text=spec.name)
        settings = view_layer.kajiya
        col = layout.column(heading="Kajiya", align=True)
        col.prop(settings, "use_pass_bounces")
        sub = col.column()
        sub.active = settings.use_pass_bounces
        sub.prop(settings, "bounce_passes")
        col.prop(settings, "use_denoising_data")
        col.prop(settings, "use_pass_std_error")
        col.prop(settings, "use_pass_sample_count")


# the (min, max) property pairs a panorama type draws: (property prefix, label)
_PANORAMA_RANGES = {
    'EQUIRECTANGULAR': (("latitude", "Latitude"), ("longitude", "Longitude")),
    'CENTRAL_CYLINDRICAL': (("central_cylindrical_range_v", "Height"), ("central_cylindrical_range_u", "Longitude")),
}


class KAJIYA_DATA_PT_panorama(bpy.types.Panel):
    """The panoramic camera's settings inside Blender's Lens panel, which draws them for Cycles (and EEVEE) only."""
    bl_label = "Panorama"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "data"
    bl_parent_id = "DATA_PT_lens"
    bl_options = {'HIDE_HEADER'}
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        cam = getattr(context, "camera", None)
        return context.engine in cls.COMPAT_ENGINES and cam is not None and cam.type == 'PANO'

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        cam = context.camera
        col = layout.column()
        col.prop(cam, "panorama_type")
        kind = cam.panorama_type
        if kind == 'FISHEYE_EQUIDISTANT':
            col.prop(cam, "fisheye_fov")
        elif kind == 'FISHEYE_EQUISOLID':
            col.prop(cam, "fisheye_lens", text="Lens")
            col.prop(cam, "fisheye_fov")
        elif kind == 'FISHEYE_LENS_POLYNOMIAL':
            col.prop(cam, "fisheye_fov")
            for i in range(5):
                col.prop(cam, f"fisheye_polynomial_k{i}", text=f"K{i}")
        for prefix, label in _PANORAMA_RANGES.get(kind, ()):
            sub = col.column(align=True)
            sub.prop(cam, f"{prefix}_min", text=f"{label} Min")
            sub.prop(cam, f"{prefix}_max", text="Max")
        if kind == 'CENTRAL_CYLINDRICAL':
            col.prop(cam, "central_cylindrical_radius", text="Cylinder Radius")


classes = (KAJIYA_RENDER_PT_sampling, KAJIYA_RENDER_PT_sampling_adaptive, KAJIYA_RENDER_PT_light_paths,
           KAJIYA_RENDER_PT_performance, KAJIYA_VIEWLAYER_PT_passes, KAJIYA_DATA_PT_panorama)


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

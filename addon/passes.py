"""Which render passes a view layer wants, under Blender's names, and how each is registered and written.

Blender's own toggles (view_layer.use_pass_*) drive the passes that exist in Blender; Kajiya's own live on
view_layer.kajiya (properties.KajiyaViewLayerSettings): the Neumann-series Bounce passes, the denoising data,
Std Error and Sample Count. Names and channel ids follow Cycles so existing compositor setups work.
"""
from dataclasses import dataclass

from ..engine_core import bounce_pass_names


@dataclass(frozen=True)
class PassSpec:
    name: str        # Blender pass and socket name
    chan_id: str     # channel letters, e.g. "RGB", "XYZ", "Z"
    kind: str        # register_pass type: 'COLOR', 'VECTOR' or 'VALUE'
    toggle: str      # view_layer attribute that enables it ("" = Kajiya's own setting decides)

    @property
    def channels(self):
        return len(self.chan_id)


BLENDER_PASSES = (
    PassSpec("Depth", "Z", 'VALUE', "use_pass_z"),
    PassSpec("Position", "XYZ", 'VECTOR', "use_pass_position"),
    PassSpec("Normal", "XYZ", 'VECTOR', "use_pass_normal"),
    PassSpec("UV", "UVA", 'VECTOR', "use_pass_uv"),
    PassSpec("Object Index", "X", 'VALUE', "use_pass_object_index"),
    PassSpec("Material Index", "X", 'VALUE', "use_pass_material_index"),
    PassSpec("Emission", "RGB", 'COLOR', "use_pass_emit"),
    PassSpec("Environment", "RGB", 'COLOR', "use_pass_environment"),
    PassSpec("Diffuse Color", "RGB", 'COLOR', "use_pass_diffuse_color"),
    PassSpec("Glossy Color", "RGB", 'COLOR', "use_pass_glossy_color"),
    PassSpec("Transmission Color", "RGB", 'COLOR', "use_pass_transmission_color"),
)
DENOISING = (PassSpec("Denoising Normal", "XYZ", 'VECTOR', ""), PassSpec("Denoising Albedo", "RGB", 'COLOR', ""))
STD_ERROR = PassSpec("Std Error", "RGB", 'COLOR', "")
SAMPLE_COUNT = PassSpec("Sample Count", "X", 'VALUE', "")


def enabled_passes(b_view_layer):
    """PassSpecs the view layer asks for (Combined excluded: it always exists)."""
    specs = [p for p in BLENDER_PASSES if getattr(b_view_layer, p.toggle, False)]
    settings = getattr(b_view_layer, "kajiya", None)
    if settings is None:
        return specs
    if settings.use_denoising_data:
        specs += DENOISING
    if settings.use_pass_bounces:
        specs += [PassSpec(n, "RGB", 'COLOR', "") for n in bounce_pass_names(settings.bounce_passes + 1)]
    if settings.use_pass_std_error:
        specs.append(STD_ERROR)
    if settings.use_pass_sample_count:
        specs.append(SAMPLE_COUNT)
    return specs


def core_request(specs):
    """(aov names, bounce pass count) for the core's RenderSettings."""
    from ..engine_core import AOV_CHANNELS
    aovs = tuple(p.name for p in specs if p.name in AOV_CHANNELS)
    bounces = sum(1 for p in specs if p.name.startswith("Bounce "))
    return aovs, bounces

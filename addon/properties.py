"""Kajiya's settings, one PropertyGroup per datablock kind (Cycles' layout): scene.kajiya.

Names and meanings mirror Cycles' (scene.cycles.samples, max_bounces, seed, time_limit) so artists and scripts
carry over.
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

from . import presets
from .backend import ITEMS as BACKEND_ITEMS


def _edited(self, context):
    presets.edited(self, context)


def _clamp(kind, limits):
    """Cycles' sample clamp of one kind of contribution (Clamp Direct / Indirect): a limit, 0 = off."""
    return FloatProperty(name=f"Clamp {kind}", default=0.0, min=0.0, update=_edited,
                         description=f"As Cycles: limit {limits}")


class KajiyaRenderSettings(bpy.types.PropertyGroup):
    preset: EnumProperty(
        name="Preset", items=presets.ITEMS, get=presets.get_preset, set=presets.set_preset,
        description="Sampling preset; editing any of its settings makes it Custom, and your Custom values come "
                    "back when you pick Custom again")
    samples: IntProperty(
        name="Samples", default=64, min=1, max=1 << 24, update=_edited,
        description="Number of samples per pixel (paths traced through each pixel); with adaptive sampling, the "
                    "most any pixel gets")
    use_adaptive_sampling: BoolProperty(
        name="Adaptive Sampling", default=False, update=_edited,
        description="As Cycles: spend samples where the noise is worst and stop each pixel once its relative "
                    "error is below the threshold. Stopping on the samples' own noise darkens slightly: measured "
                    "-0.1 % on the Cornell box, -0.5 % in a worst case (tests/core/test_adaptive.py)")
    adaptive_threshold: FloatProperty(
        name="Noise Threshold", default=0.01, min=0.0, max=1.0, precision=4, step=0.1, update=_edited,
        description="Relative standard error of a pixel's luminance (measured over its 3x3 neighbourhood) at "
                    "which it stops sampling; 0 keeps sampling the noisiest pixels first until Max Samples or the "
                    "time limit")
    adaptive_min_samples: IntProperty(
        name="Min Samples", default=0, min=0, max=1 << 16, update=_edited,
        description="Samples every pixel gets before adaptive sampling decides (rounded up to a power of two, at "
                    "least 4); 0 picks about the square root of Max Samples. More is less likely to miss rare "
                    "bright paths")
    max_bounces: IntProperty(
        name="Max Bounces", default=12, min=0, max=1024, update=_edited,
        description="Total maximum number of bounces, as in Cycles: a path reflects at most Max Bounces + 1 "
                    "times. Russian roulette ends most paths earlier without bias")
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Seed of the random numbers: the same seed gives the same image, bit for bit")
    time_limit: FloatProperty(
        name="Time Limit", default=0.0, min=0.0, subtype='TIME_ABSOLUTE',
        description="Stop rendering after this many seconds, the scene's export included (0 means no limit); "
                    "each pixel is normalised by its own sample count and gets at least its first sample (a limit "
                    "that runs out during the export renders nothing, with an error)")

    noise_threshold: FloatProperty(
        name="Halt at Image Noise", default=0.0, min=0.0, max=1.0, precision=4, step=0.1,
        description="Stop when the image's estimated relative error (RMS standard error over mean radiance) falls "
                    "below this (0 = off). After a short pilot the status bar predicts the time to reach it")
    sample_clamp_direct: _clamp("Direct", "the brightest channel of each direct-light contribution (0 = off). Less "
                                          "noise from bright lights, darker than the truth (biased)")
    sample_clamp_indirect: _clamp("Indirect", "each indirect-light contribution (0 = off). Removes fireflies at the "
                                              "cost of bias, measured in tests/core/test_clamp.py")
    light_samples: IntProperty(
        name="Light Samples", default=1, min=1, max=64, update=_edited,
        description="Shadow rays toward emitters at every path vertex (splitting): less noise from lights, "
                    "more time per sample")
    estimator: EnumProperty(
        name="Estimator", default='PATH', update=_edited,
        items=(('PATH', "Path Tracing", "Kajiya's estimator: every bounce, unbiased"),
               ('DIRECT', "Direct Light", "Emission plus light reflected once (the first two terms of the "
                                          "Neumann series): fast, biased dark"),
               ('WHITTED', "Whitted", "Mirror and glass chains plus direct light at the first rough surface")),
        description="Which terms of the rendering equation's Neumann series are estimated")
    sampling_pattern: EnumProperty(
        name="Pattern", default='SOBOL_BURLEY', update=_edited,
        items=(('SOBOL_BURLEY', "Sobol-Burley", "Owen-scrambled Sobol: one sample per stratum, less noise"),
               ('INDEPENDENT', "Independent", "Independent random numbers (for comparison)")),
        description="Random number pattern (as Cycles' Pattern)")
    backend: EnumProperty(
        name="Backend", default='AUTO', items=BACKEND_ITEMS,
        description="What shades the paths: compiled kernels, or the NumPy core. Both give the same image up to "
                    "noise; the compiled kernels are faster and are compiled once per computer (the first render "
                    "after installing waits for it)")

    def to_core(self, b_scene):
        """The core's RenderSettings for this scene (threads from Blender's Performance panel). Batch renders
        (``blender -b``, bpy scripts) trace on forked worker processes where the platform allows (faster:
        engine_core/workers.py); the interactive application keeps threads, never forking its own UI process."""
        import bpy
        from ..engine_core import RenderSettings
        threads = b_scene.render.threads if b_scene.render.threads_mode == 'FIXED' else 0
        return RenderSettings(samples=self.samples, max_bounces=self.max_bounces, seed=self.seed,
                              time_limit=self.time_limit, threads=threads or _cpu_count(),
                              light_samples=self.light_samples, estimator=self.estimator,
                              stratified=self.sampling_pattern == 'SOBOL_BURLEY',
                              transparent=bool(b_scene.render.film_transparent),
                              noise_threshold=self.noise_threshold, clamp_direct=self.sample_clamp_direct,
                              clamp_indirect=self.sample_clamp_indirect,
                              use_adaptive=self.use_adaptive_sampling, adaptive_threshold=self.adaptive_threshold,
                              adaptive_min_samples=self.adaptive_min_samples, backend=self.backend,
                              workers="AUTO" if bpy.app.background else "THREADS")


def _cpu_count():
    import os
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


class KajiyaViewLayerSettings(bpy.types.PropertyGroup):
    """Kajiya's passes that Blender has no toggle for (view_layer.kajiya)."""
    use_pass_bounces: BoolProperty(
        name="Bounces", default=False,
        description="The terms of the rendering equation's Neumann series as passes: Bounce 0 (emission seen "
                    "directly), Bounce 1 (direct light), ... and a last pass with every higher term; they sum to "
                    "Combined")
    bounce_passes: IntProperty(
        name="Bounce Passes", default=3, min=1, max=32,
        description="Number of single-term passes before the last one, which holds all higher terms")
    use_denoising_data: BoolProperty(
        name="Denoising Data", default=False,
        description="Denoising Normal and Denoising Albedo passes, for the compositor's Denoise node")
    use_pass_std_error: BoolProperty(
        name="Std Error", default=False,
        description="Per-pixel standard error of the Combined estimate (from its running variance)")
    use_pass_sample_count: BoolProperty(
        name="Sample Count", default=False, description="Samples taken in each pixel")


classes = (KajiyaRenderSettings, KajiyaViewLayerSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kajiya = PointerProperty(type=KajiyaRenderSettings, name="Kajiya Render Settings")
    bpy.types.ViewLayer.kajiya = PointerProperty(type=KajiyaViewLayerSettings, name="Kajiya View Layer Settings")


def unregister():
    del bpy.types.ViewLayer.kajiya
    del bpy.types.Scene.kajiya
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)

"""Kajiya's settings, one PropertyGroup per datablock kind (Cycles' layout): scene.kajiya.

Names and meanings mirror Cycles' (scene.cycles.samples, max_bounces, seed, time_limit) so artists and scripts
carry over.
"""
import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, PointerProperty


class KajiyaRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(
        name="Samples", default=64, min=1, max=1 << 24,
        description="Number of samples per pixel (paths traced through each pixel)")
    max_bounces: IntProperty(
        name="Max Bounces", default=12, min=0, max=1024,
        description="Total maximum number of bounces, as in Cycles: a path reflects at most Max Bounces + 1 "
                    "times. Russian roulette ends most paths earlier without bias")
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Seed of the random numbers: the same seed gives the same image, bit for bit")
    time_limit: FloatProperty(
        name="Time Limit", default=0.0, min=0.0, subtype='TIME_ABSOLUTE',
        description="Stop rendering after this many seconds (0 means no limit); each pixel is normalised by its "
                    "own sample count")

    light_samples: IntProperty(
        name="Light Samples", default=1, min=1, max=64,
        description="Shadow rays toward emitters at every path vertex (splitting): less noise from lights, "
                    "more time per sample")
    estimator: EnumProperty(
        name="Estimator", default='PATH',
        items=(('PATH', "Path Tracing", "Kajiya's estimator: every bounce, unbiased"),
               ('DIRECT', "Direct Light", "Emission plus light reflected once (the first two terms of the "
                                          "Neumann series): fast, biased dark"),
               ('WHITTED', "Whitted", "Mirror and glass chains plus direct light at the first rough surface")),
        description="Which terms of the rendering equation's Neumann series are estimated")
    sampling_pattern: EnumProperty(
        name="Pattern", default='SOBOL_BURLEY',
        items=(('SOBOL_BURLEY', "Sobol-Burley", "Owen-scrambled Sobol: one sample per stratum, less noise"),
               ('INDEPENDENT', "Independent", "Independent random numbers (for comparison)")),
        description="Random number pattern (as Cycles' Pattern)")

    def to_core(self, b_scene):
        """The core's RenderSettings for this scene (threads from Blender's Performance panel)."""
        from ..engine_core import RenderSettings
        threads = b_scene.render.threads if b_scene.render.threads_mode == 'FIXED' else 0
        return RenderSettings(samples=self.samples, max_bounces=self.max_bounces, seed=self.seed,
                              time_limit=self.time_limit, threads=threads or _cpu_count(),
                              light_samples=self.light_samples, estimator=self.estimator,
                              stratified=self.sampling_pattern == 'SOBOL_BURLEY')


def _cpu_count():
    import os
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


classes = (KajiyaRenderSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.kajiya = PointerProperty(type=KajiyaRenderSettings, name="Kajiya Render Settings")


def unregister():
    del bpy.types.Scene.kajiya
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)

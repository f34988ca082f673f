"""KajiyaRenderEngine: the thin RenderEngine that hands the depsgraph to the core and the film back to Blender."""
import traceback

import bpy

from . import output, passes
from .export import export_scene


class KajiyaRenderEngine(bpy.types.RenderEngine):
    bl_idname = "KAJIYA"
    bl_label = "Kajiya"
    bl_use_preview = False              # material previews stay with EEVEE
    bl_use_shading_nodes_custom = False  # show Blender's shader nodes (Principled BSDF UI)
    bl_use_postprocess = True            # keep the compositor and sequencer
    bl_use_eevee_viewport = True         # Material Preview in the viewport through EEVEE

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)

    def render(self, depsgraph):
        b_scene = depsgraph.scene
        width, height = render_size(b_scene)
        if width < 1 or height < 1:
            self._fail(f"Resolution {width}x{height} after percentage: nothing to render")
            return
        layer = depsgraph.view_layer.name
        specs = passes.enabled_passes(depsgraph.view_layer)
        for spec in specs:                                  # the result gets these passes besides Combined
            self.add_pass(spec.name, spec.channels, spec.chan_id, layer=layer)
        result = self.begin_result(0, 0, width, height, layer=layer)
        self._stamp = {}
        try:
            self._render(depsgraph, b_scene, width, height, result, specs)
        except Exception as exc:                       # reported, never swallowed silently
            traceback.print_exc()
            self._fail(f"Kajiya: {type(exc).__name__}: {exc}")
        finally:
            self.end_result(result)
        self._write_stamp()

    def _write_stamp(self):
        """Seed, samples and the relative error into the image's metadata (EXR header): only after end_result."""
        if not self._stamp:
            return
        final = self.get_result()
        if final is None:
            return
        for key, value in self._stamp.items():
            final.stamp_data_add_field(key, value)

    def update_render_passes(self, scene=None, renderlayer=None):
        """Tell the compositor which sockets the Render Layers node has (before any render)."""
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", 'COLOR')
        for spec in passes.enabled_passes(renderlayer):
            self.register_pass(scene, renderlayer, spec.name, spec.channels, spec.chan_id, spec.kind)

    def _render(self, depsgraph, b_scene, width, height, result, specs):
        from ..engine_core import render

        self.update_stats("", "Kajiya | Exporting scene")
        scene, camera, report = export_scene(depsgraph, width, height, test_break=self.test_break)
        for message in report.warnings:
            self.report({'WARNING'}, message)
        if self.test_break():
            return
        settings = b_scene.kajiya.to_core(b_scene)
        settings.aovs, settings.bounce_passes = passes.core_request(specs)
        if any(spec.name == "Std Error" for spec in specs):
            # two independently scrambled halves: an honest error for stratified samples (measured: +7 % MSE on
            # the Cornell box at 64 spp, calibration 1.01; one scramble's iid formula overstates it 3x)
            settings.error_batches = 2
        window = output.film_window(b_scene, width, height, result)
        summary = f"{scene.describe()} | {report.n_triangles} triangles"
        if report.warnings:
            summary += f" | {len(report.warnings)} warnings"

        def on_progress(film, fraction, stats):
            output.write_combined(result, film, window)
            self.update_result(result)
            self.update_progress(min(fraction, 1.0))
            used, peak = _memory_mb()
            self.update_memory_stats(memory_used=used, memory_peak=peak)
            line = f"Kajiya | {_sample_text(settings, stats)} | {summary}"
            if settings.noise_threshold > 0 and stats.relative_error > 0:
                line += (f" | rel. error {100 * stats.relative_error:.2f} % "
                         f"(target {100 * settings.noise_threshold:.2f} %)")
                if stats.predicted_seconds > 0:
                    line += f", about {stats.predicted_seconds:.0f} s / {stats.predicted_samples} spp to reach it"
            self.update_stats("", line)

        film, stats = render(scene, camera, settings, should_stop=self.test_break, on_progress=on_progress)
        output.write_combined(result, film, window)
        output.write_passes(result, film, specs, window)
        self._stamp = {"Kajiya Seed": str(settings.seed), "Kajiya Samples": str(stats.samples_done)}
        if settings.use_adaptive:
            self._stamp["Kajiya Adaptive"] = (f"threshold {settings.adaptive_threshold:g}, samples {stats.samples_done}"
                                              f"..{stats.samples_max} mean {stats.samples_mean:.1f}")
        line = f"Kajiya | {_sample_text(settings, stats)} | {summary}"
        if stats.nan_samples:
            message = f"{stats.nan_samples} non-finite samples dropped (NaN firewall)"
            self.report({'WARNING'}, message)
            line += f" | {message}"
        if film.batches > 1:
            rel, rel_se = film.relative_error()
            self._stamp["Kajiya Relative Error"] = f"{rel:.5f} +- {rel_se:.5f}"
            line += f" | rel. error {100 * rel:.2f} % (± {100 * rel_se:.2f} %)"
        self.update_stats("", line)
        print(f"Kajiya: {_sample_text(settings, stats)}, {stats.paths} paths in {stats.seconds:.2f} s "
              f"({stats.paths / max(stats.seconds, 1e-9):.0f} paths/s), {summary}")

    def _fail(self, message):
        self.report({'ERROR'}, message)
        self.error_set(message)


def _sample_text(settings, stats):
    """"Sample 12/64", or under adaptive sampling where the samples went and how many pixels still need more:
    "Adaptive: 31 % of pixels sampling, 12..1024 spp (mean 87), round 5"."""
    if not settings.use_adaptive:
        return f"Sample {stats.samples_done}/{settings.samples}"
    if stats.adaptive_rounds == 0:
        return f"Adaptive: pilot, sample {stats.samples_done} of each pixel (max {settings.samples})"
    pct = 100.0 / max(stats.pixels, 1)
    if stats.adaptive_active:
        state = f"{pct * stats.adaptive_active:.0f} % of pixels sampling"
    else:
        state = f"{100 - pct * stats.adaptive_capped:.0f} % of pixels below the threshold"
        if stats.adaptive_capped:
            state += f", {pct * stats.adaptive_capped:.0f} % at max samples"
    return (f"Adaptive: {state}, {stats.samples_done}..{stats.samples_max} spp (mean {stats.samples_mean:.0f}), "
            f"round {stats.adaptive_rounds}")


def _memory_mb():
    """(used, peak) resident memory of this process in MiB, for Blender's status bar."""
    try:
        import resource
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0      # KiB on Linux
    except (ImportError, ValueError):
        return 0.0, 0.0
    try:
        with open("/proc/self/statm") as fh:
            used = int(fh.read().split()[1]) * 4096 / 2 ** 20
    except OSError:
        used = peak
    return float(used), float(peak)


def render_size(b_scene):
    r = b_scene.render
    return (int(r.resolution_x * r.resolution_percentage / 100),
            int(r.resolution_y * r.resolution_percentage / 100))


classes = (KajiyaRenderEngine,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)

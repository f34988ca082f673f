"""KajiyaRenderEngine: the thin RenderEngine that hands the depsgraph to the core and the film back to Blender."""
import sys
import time
import traceback

import bpy

from . import backend, output, passes
from .export import export_scene

_cancel = [False]    # set by request_cancel(); a plain flag: it is set from a signal handler


def request_cancel():
    """Ask the render in progress in this process to stop within one wave (and any started later: batch front
    ends such as tools/render.py exit after it). The bpy module leaves Ctrl-C to Python, so Blender's test_break()
    never sees it. Safe to call from a signal handler."""
    _cancel[0] = True


def cancel_requested():
    return _cancel[0]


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

    def _should_stop(self):
        """Blender's break (Esc in the application, Ctrl-C in ``blender -b``) or request_cancel()."""
        return _cancel[0] or self.test_break()

    def _render(self, depsgraph, b_scene, width, height, result, specs):
        try:
            from ..engine_core import render, resolve_backend
        except ImportError as exc:      # a bundled wheel that this Blender's Python could not take
            raise ImportError(_missing_dependency(exc)) from exc

        # the backend this render will use (the core decides again, and may fall back for a feature the kernels do
        # not cover): Compiled without kernels is an error now, before the export
        chosen = b_scene.kajiya.backend
        try:
            planned, planned_reason = resolve_backend(chosen)
        except RuntimeError as exc:
            self._fail(f"Kajiya: {exc}. Render Properties > Performance > Backend is Compiled; Automatic renders "
                       "with the NumPy core when the compiled kernels are unavailable")
            return
        start = time.perf_counter()
        limit = float(b_scene.kajiya.time_limit)

        def export_break():          # Esc / Ctrl-C, or the time limit, which counts the export too
            return self._should_stop() or (limit > 0 and time.perf_counter() - start >= limit)

        self._status("Exporting scene")
        scene, camera, report = export_scene(depsgraph, width, height, test_break=export_break,
                                             progress=self._status)
        for message in report.warnings:
            self.report({'WARNING'}, message)
        if self._should_stop():
            return
        if report.cancelled:
            self._fail(f"Kajiya: the time limit ({limit:g} s) ran out while exporting the scene: nothing rendered")
            return
        if planned == "COMPILED":       # the kernels compiling at registration (backend.py) overlap the export
            wait_start = time.perf_counter()
            if not backend.wait_warm(self._status, self._should_stop):
                return
            start += time.perf_counter() - wait_start     # the time limit does not count the one-off compile
        settings = b_scene.kajiya.to_core(b_scene)
        if settings.time_limit > 0:          # what the export left of the limit (Cycles' excludes its sync)
            settings.time_limit = max(settings.time_limit - (time.perf_counter() - start), 1e-3)
        settings.aovs, settings.bounce_passes = passes.core_request(specs)
        if any(spec.name == "Std Error" for spec in specs):
            # two independently scrambled halves: an honest error for stratified samples (measured: +7 % MSE on
            # the Cornell box at 64 spp, calibration 1.01; one scramble's iid formula overstates it 3x)
            settings.error_batches = 2
        window = output.film_window(b_scene, width, height, result)
        summary = f"{scene.describe()} | {report.n_triangles} triangles"
        if report.warnings:
            summary += f" | {len(report.warnings)} warnings"

        def backend_text(stats):       # "compiled" or "NumPy core": the core's word, else what resolve said
            return backend.stats_text(stats.backend or (planned if planned == "NUMPY" else ""))

        # batch renders print a progress line; their status line (update_stats) has no window to show in, and
        # bpy 4.2 prints each one to stdout, which would be a second line per second
        progress = BatchProgress(start) if bpy.app.background else None

        def on_progress(film, fraction, stats):
            if progress is not None:
                progress.update(_sample_text(settings, stats), fraction,
                                _eta(fraction, time.perf_counter() - trace_start, settings, stats))
            output.write_combined(result, film, window)
            self.update_result(result)
            self.update_progress(min(fraction, 1.0))
            used, peak = _memory_mb()
            self.update_memory_stats(memory_used=used, memory_peak=peak)
            line = f"Kajiya | {_sample_text(settings, stats)} | {summary}"
            if backend_text(stats):
                line += f" | {backend_text(stats)}"
            if settings.noise_threshold > 0 and stats.relative_error > 0:
                line += (f" | rel. error {100 * stats.relative_error:.2f} % "
                         f"(target {100 * settings.noise_threshold:.2f} %)")
                if stats.predicted_seconds > 0:
                    line += f", about {stats.predicted_seconds:.0f} s / {stats.predicted_samples} spp to reach it"
            if progress is None:
                self.update_stats("", line)

        trace_start = time.perf_counter()
        film, stats = render(scene, camera, settings, should_stop=self._should_stop, on_progress=on_progress)
        output.write_combined(result, film, window)
        output.write_passes(result, film, specs, window)
        self._stamp = {"Kajiya Seed": str(settings.seed), "Kajiya Samples": str(stats.samples_done)}
        if settings.use_adaptive:
            self._stamp["Kajiya Adaptive"] = (f"threshold {settings.adaptive_threshold:g}, samples {stats.samples_done}"
                                              f"..{stats.samples_max} mean {stats.samples_mean:.1f}")
        line = f"Kajiya | {_sample_text(settings, stats)} | {summary}"
        if backend_text(stats):
            line += f" | {backend_text(stats)}"
        note = stats.backend_note
        if not stats.backend and planned == "NUMPY" and chosen != "NUMPY":
            note = f"compiled kernels unavailable: {planned_reason}"
        message = backend.fallback_message(chosen, stats.backend or planned, note)
        if message is not None:     # once per session: the stats line says "NumPy core" on every render
            self.report({'WARNING'}, message)
        for message in geometry_warnings(stats):
            self.report({'WARNING'}, message)
            line += f" | {message}"
        if stats.nan_samples:
            message = f"{stats.nan_samples} non-finite samples dropped (NaN firewall)"
            self.report({'WARNING'}, message)
            line += f" | {message}"
        if film.batches > 1:
            rel, rel_se = film.relative_error()
            self._stamp["Kajiya Relative Error"] = f"{rel:.5f} +- {rel_se:.5f}"
            line += f" | rel. error {100 * rel:.2f} % (± {100 * rel_se:.2f} %)"
        self.update_stats("", line)
        print(f"Kajiya: {_sample_text(settings, stats)}{' (cancelled)' if stats.cancelled else ''}, "
              f"{stats.paths} paths in {stats.seconds:.2f} s "
              f"({stats.paths / max(stats.seconds, 1e-9):.0f} paths/s), {summary}"
              f"{', ' + backend_text(stats) if backend_text(stats) else ''}", flush=True)

    def _status(self, text):
        """A status line: "Kajiya | text" in the application's status bar; "Kajiya: text" on stdout (flushed) in
        batch renders, where bpy 4.2 would print every update_stats call as its own line anyway (and "Kajiya |"
        lines are the progress lines)."""
        if bpy.app.background:
            print(f"Kajiya: {text}", flush=True)
        else:
            self.update_stats("", f"Kajiya | {text}")

    def _fail(self, message):
        self.report({'ERROR'}, message)
        self.error_set(message)


class BatchProgress:
    """The progress line of a batch render (``blender -b``, ./kajiya render), on stdout and flushed:

        Kajiya | Sample 12/64 | 18.8 % | elapsed 0:03 | ETA 0:14

    at most about once a second (a log must not fill with a line per wave), the first about a second after the
    render started. Why: without a window nothing else shows that a long render is alive, or when it will end."""
    interval = 1.0
    slack = 0.05    # the core calls about every second by its own clock: without slack its jitter would skip
                    # every other call and print every two seconds

    def __init__(self, start, clock=time.perf_counter):
        self.start, self.clock = start, clock
        self.last = start

    def update(self, sample_text, fraction, eta):
        """Print the line if a second has passed since the last one; returns the line printed, or None."""
        now = self.clock()
        if now - self.last < self.interval - self.slack:
            return None
        self.last = now
        line = (f"Kajiya | {sample_text} | {100 * min(max(fraction, 0.0), 1.0):.1f} % | "
                f"elapsed {_clock(now - self.start)} | ETA {'--:--' if eta is None else _clock(eta)}")
        print(line, file=sys.stdout, flush=True)
        return line


def _eta(fraction, elapsed, settings, stats):
    """Seconds left: the tracing time so far scaled by the work left, capped by the time limit and by the noise
    target's prediction; None before any work is done. Past the time limit the render still finishes the pass of
    every pixel's first sample (engine_core.render), so the limit caps it at what that pass has left."""
    if fraction <= 0:
        return None
    eta = elapsed * (1.0 - min(fraction, 1.0)) / fraction
    if settings.time_limit > 0:
        first_pass_left = elapsed * max(1.0 / max(settings.samples, 1) - fraction, 0.0) / fraction
        eta = min(eta, max(settings.time_limit - elapsed, first_pass_left))
    if stats.predicted_seconds > 0:
        eta = min(eta, stats.predicted_seconds - elapsed)
    return max(eta, 0.0)


def _clock(seconds):
    """0:07, 12:34, 1:02:03."""
    s = int(seconds)
    h, m = s // 3600, s // 60 % 60
    return f"{h}:{m:02d}:{s % 60:02d}" if h else f"{m}:{s % 60:02d}"


def geometry_warnings(stats):
    """One line per kind of triangle the core left out of the scene, saying how many and why."""
    out = []
    if stats.triangles_nonfinite:
        out.append(f"{stats.triangles_nonfinite} triangles dropped: a vertex is not a finite float32 number "
                   "(NaN, inf or beyond 3.4e38)")
    if stats.triangles_far:
        out.append(f"{stats.triangles_far} triangles dropped: over 1e18 m across (up to {stats.far_extent:.3g} m), "
                   "beyond float32 ray intersection (Cycles does not render them either)")
    if stats.triangles_outliers:
        out.append(f"{stats.triangles_outliers} triangles up to {stats.far_extent:.3g} m across, over 2^20 times "
                   f"the rest of the scene ({stats.scene_extent:.3g} m): a stray vertex? Rendered, but left out of "
                   "the scene's bounds")
    return out


def _missing_dependency(exc):
    """What to tell an artist whose Blender lacks a package Kajiya bundles (e.g. a newer Python than the wheels)."""
    python = "{}.{}".format(*sys.version_info[:2])
    return (f"cannot load {exc.name or 'a bundled package'} ({exc}). This Kajiya bundles its wheels (embreex, "
            f"OpenEXR) for Python 3.11 and 3.13 (Blender 4.2 to 5.3); this Blender runs Python {python}")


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

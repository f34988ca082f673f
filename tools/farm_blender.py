"""The bpy side of ./kajiya farm (tools/farm.py): export each frame's core scene once, and make the PNGs.

    python tools/farm_blender.py export SCENE.blend JOB_DIR --frames 1-3 [--samples N]   -> JOB_DIR/manifest.json
    python tools/farm_blender.py png SCENE.blend EXR PNG [EXR PNG ...]                     Combined -> PNG

The export writes, per frame, the core's Scene/Camera/RenderSettings as two content-addressed blobs
(engine_core/farm.save_frame): a frame whose geometry did not change reuses the previous frame's geometry file.
The PNG step loads Combined from the farm's multilayer EXR and saves it through the scene's view transform, as
./kajiya render does. Only this file (and addon/) imports bpy; the driver and the workers never do.
"""
import argparse
import importlib
import json
import os
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import addon_loader  # noqa: E402


def parse_frames(text, default):
    """"1-250", "7", "1,3,5-6" -> [frames]; None -> ``default``."""
    if not text:
        return list(default)
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def export_frames(b_scene, job_dir, frames, samples=None, seed=None, say=print):
    """Export ``frames`` of the open scene into ``job_dir`` (blobs in job_dir/scene/); returns the manifest dict
    (also written to job_dir/manifest.json). A frame that cannot be exported raises naming the frame."""
    import bpy
    module = addon_loader.register()
    export = importlib.import_module(f"{module.__name__}.addon.export")
    passes = importlib.import_module(f"{module.__name__}.addon.passes")
    engine = importlib.import_module(f"{module.__name__}.addon.engine")
    farm = importlib.import_module(f"{module.__name__}.engine_core.farm")
    job_dir = pathlib.Path(job_dir)
    blobs = job_dir / "scene"
    manifest = {"blend": bpy.data.filepath, "frames": {}, "written_bytes": 0, "export_seconds": 0.0}
    for message in farm_differences(b_scene.kajiya):       # settings the farm cannot honour, said once a job
        say(message)
    for frame in frames:
        t0 = time.perf_counter()
        b_scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        width, height = engine.render_size(b_scene)
        if width < 1 or height < 1:
            raise ValueError(f"frame {frame}: resolution {width}x{height} after percentage: nothing to render")
        specs = passes.enabled_passes(depsgraph.view_layer)
        scene, camera, report = export.export_scene(depsgraph, width, height)
        settings = b_scene.kajiya.to_core(b_scene)
        if samples is not None:
            settings.samples = int(samples)
        if seed is not None:
            settings.seed = int(seed)
        settings.aovs, settings.bounce_passes = passes.core_request(specs)
        if any(spec.name == "Std Error" for spec in specs) or settings.noise_threshold > 0:
            settings.error_batches = 2      # as addon/engine.py: an honest error (and the farm's halting rule)
        settings.use_adaptive = False       # per-pixel adaptive plans need the whole film: not split (README)
        f = farm.save_frame(blobs, frame, scene, camera, settings, [(s.name, s.chan_id) for s in specs])
        seconds = time.perf_counter() - t0
        manifest["frames"][str(frame)] = {
            "geometry": f.geometry, "rest": f.rest, "width": width, "height": height,
            "samples": settings.samples, "seed": settings.seed, "batches": max(1, settings.error_batches),
            "noise_threshold": settings.noise_threshold, "layer": depsgraph.view_layer.name,
            "passes": [(s.name, s.chan_id) for s in specs], "warnings": report.warnings, "export_seconds": seconds}
        manifest["written_bytes"] += f.written
        manifest["export_seconds"] += seconds
        say(f"exported frame {frame}: {report.n_triangles} triangles, {f.written} bytes written in {seconds:.2f} s")
    tmp = job_dir / f"manifest.tmp-{os.getpid()}.json"
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, job_dir / "manifest.json")
    return manifest


def farm_differences(kajiya_settings):
    """What the farm renders differently from F12 for these scene.kajiya settings, one message each: a time limit
    (the splits run on other machines, each to its samples) and per-pixel adaptive sampling (its plan needs the whole
    film, which the farm splits) do not apply there."""
    out = []
    if kajiya_settings.time_limit > 0:
        out.append(f"the time limit ({kajiya_settings.time_limit:g} s) does not apply on the farm: every frame "
                   f"renders its samples, or stops at the noise threshold if one is set")
    if kajiya_settings.use_adaptive_sampling:
        out.append("adaptive sampling plans from the whole film, which the farm splits: every frame renders its "
                   "samples uniformly")
    return out


def write_pngs(b_scene, pairs):
    """Each (exr, png): Combined of the farm's EXR saved as PNG through the scene's view transform (temp + rename)."""
    import bpy
    import numpy as np
    import OpenEXR
    settings = b_scene.render.image_settings
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    for exr, png in pairs:
        with OpenEXR.File(str(exr), separate_channels=True) as f:
            channels = f.channels()
            name = next(k for k in channels if k.endswith("Combined.R"))[:-1]
            rgba = np.stack([channels[name + c].pixels for c in "RGBA"], axis=-1).astype(np.float32)
        h, w = rgba.shape[:2]
        image = bpy.data.images.new("kajiya-farm", w, h, alpha=True, float_buffer=True)
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())    # Blender's rows run bottom up
        tmp = pathlib.Path(png).with_name(f"{pathlib.Path(png).stem}.tmp-{os.getpid()}.png")
        image.save_render(str(tmp), scene=b_scene)
        os.replace(tmp, png)
        bpy.data.images.remove(image)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="farm_blender")
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export")
    e.add_argument("blend")
    e.add_argument("job_dir")
    e.add_argument("--frames")
    e.add_argument("--samples", type=int)
    e.add_argument("--seed", type=int)
    p = sub.add_parser("png")
    p.add_argument("blend")
    p.add_argument("files", nargs="+")
    args = ap.parse_args(argv)
    import bpy
    addon_loader.register()
    bpy.ops.wm.open_mainfile(filepath=str(pathlib.Path(args.blend).resolve()))
    b_scene = bpy.context.scene
    if args.cmd == "export":
        frames = parse_frames(args.frames, range(b_scene.frame_start, b_scene.frame_end + 1))
        export_frames(b_scene, args.job_dir, frames, args.samples, args.seed,
                      say=lambda m: print(f"kajiya farm: {m}", file=sys.stderr, flush=True))
    else:
        write_pngs(b_scene, list(zip(args.files[0::2], args.files[1::2])))
    return 0


if __name__ == "__main__":
    code = 1
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    except Exception as exc:                      # one clear line: the frame is in the message
        print(f"kajiya farm: export failed: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code = 1
    addon_loader.exit_process(code)

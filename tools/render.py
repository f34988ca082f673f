"""Render a .blend with Kajiya to OUT_STEM.exr (linear, float) and OUT_STEM.png (the scene's view transform).

    ./kajiya render blend_scenes/cornell_box.blend out/cornell_box [--samples N] [--seed S] [--engine CYCLES]
"""
import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import addon_loader  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("blend")
    ap.add_argument("out_stem", help="output path without extension; .exr and .png are written")
    ap.add_argument("--samples", type=int)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--engine", default="KAJIYA", help="KAJIYA (default) or CYCLES, for comparison")
    args = ap.parse_args(argv)

    import bpy
    addon_loader.register()
    bpy.ops.wm.open_mainfile(filepath=str(pathlib.Path(args.blend).resolve()))
    scene = bpy.context.scene
    scene.render.engine = args.engine
    if args.samples is not None:
        scene.kajiya.samples = args.samples
        scene.cycles.samples = args.samples
    if args.seed is not None:
        scene.kajiya.seed = args.seed
        scene.cycles.seed = args.seed
    stem = pathlib.Path(args.out_stem).resolve()
    stem.parent.mkdir(parents=True, exist_ok=True)
    settings = scene.render.image_settings
    settings.file_format = 'OPEN_EXR'
    settings.color_depth = '32'
    scene.render.filepath = str(stem) + ".exr"
    scene.render.use_file_extension = False
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - start
    exr = pathlib.Path(scene.render.filepath)
    if not exr.exists():
        print(f"render failed: {exr} was not written (see the errors above)", file=sys.stderr)
        return 1
    image = bpy.data.images.load(str(exr))
    png = str(stem) + ".png"
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    image.save_render(png, scene=scene)
    print(f"wrote {exr} and {png} in {seconds:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

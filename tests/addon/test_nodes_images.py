"""Image Texture against Cycles on the flat-lit rig: alpha modes by which outputs are linked, colour spaces of byte
images (converted by Blender's OCIO), a node without an image, the Sphere, Tube and Box projections (on a rotated
sphere), UDIM tiles and image sequences. Each case is also compared with a deliberately wrong variant (negative
control)."""
import bpy
import numpy as np
import pytest

import nodes_rig as R
from engine_core.nodes.textures import srgb_to_linear
from kajiya_testing import render_cycles


def _half_transparent():
    y, x = np.meshgrid((np.arange(8) + 0.5) / 8, (np.arange(8) + 0.5) / 8, indexing="ij")
    px = np.stack([0.2 + 0.7 * x, 0.9 - 0.6 * y, 0.3 + 0.0 * x, 0.25 + 0.5 * x], -1)
    return px


def _render(tmp_path, make_image, outputs):
    sc, plane = R.scene()
    img = make_image()
    tree, emission = R.emission_material(plane)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = img, 'Closest'
    if outputs == "Alpha":
        tree.links.new(tex.outputs["Alpha"], emission.inputs["Color"])
    elif outputs == "Color":
        tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
    else:                                        # both: Color x Alpha, the Alpha output linked
        mul = tree.nodes.new("ShaderNodeMix")
        mul.data_type, mul.blend_type = 'RGBA', 'MULTIPLY'
        mul.inputs["Factor"].default_value = 1.0
        tree.links.new(tex.outputs["Color"], mul.inputs[6])
        tree.links.new(tex.outputs["Alpha"], mul.inputs[7])
        tree.links.new(mul.outputs[2], emission.inputs["Color"])
    return R.render_both(sc, tmp_path, samples=4)


@pytest.mark.parametrize("mode", ['STRAIGHT', 'PREMUL', 'CHANNEL_PACKED', 'NONE'])
@pytest.mark.parametrize("outputs", ["Color", "Alpha", "both"])
def test_alpha_modes_match_cycles(kajiya, tmp_path, mode, outputs):
    kaj, cyc = _render(tmp_path, lambda: R.image("half", _half_transparent(), alpha_mode=mode), outputs)
    err = np.abs(kaj - cyc) / np.maximum(np.abs(cyc), 1e-2)
    assert np.mean(err < 0.01) > 0.9975, (mode, outputs, float(err.max()))


def test_alpha_control_fails(kajiya, tmp_path):
    """Negative control: a straight image's Color with Alpha linked vs the same image's Color alone differ."""
    make = lambda: R.image("half", _half_transparent(), alpha_mode='STRAIGHT')  # noqa: E731
    _, cyc_both = _render(tmp_path, make, "both")
    kaj_color, _ = _render(tmp_path, make, "Color")
    assert np.median(np.abs(kaj_color - cyc_both) / np.maximum(cyc_both, 1e-2)) > 0.05


@pytest.mark.parametrize("space", ['ACEScg', 'Linear Rec.2020', 'AgX Log', 'Filmic Log', 'Linear CIE-XYZ D65'])
def test_byte_colour_spaces_match_cycles(kajiya, tmp_path, space):
    """Cycles converts such images to half floats at load (texels bit-exact, measured); out-of-gamut texels are
    negative there, and Kajiya's emission clamps negative radiance to 0: compared against Cycles clamped alike."""
    px = _half_transparent()
    px[..., 3] = 1.0
    path = tmp_path / "img.png"

    def make():
        img = bpy.data.images.new("b", 8, 8, alpha=True)
        img.pixels.foreach_set(px.astype(np.float32).ravel())
        img.filepath_raw, img.file_format = str(path), 'PNG'
        img.save()
        bpy.data.images.remove(img)
        img = bpy.data.images.load(str(path))
        img.colorspace_settings.name = space
        return img
    kaj, cyc = _render(tmp_path, make, "Color")
    cyc = np.maximum(cyc, 0.0)
    err = np.abs(kaj - cyc) / np.maximum(np.abs(cyc), 1e-2)
    print(space, "max", float(err.max()), "mean", float(err.mean()))
    assert np.mean(err < 0.01) > 0.9975, (space, float(err.max()))
    # negative control: the raw byte values (no conversion) do not match Cycles
    raw = px[::-1, :, :3].repeat(4, 0).repeat(4, 1)
    assert np.median(np.abs(raw - cyc) / np.maximum(np.abs(cyc), 1e-2)) > 0.02


def test_no_image_matches_cycles(kajiya, tmp_path):
    sc, plane = R.scene()
    tree, emission = R.emission_material(plane)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
    kaj, cyc = R.render_both(sc, tmp_path, samples=1)
    print("no image: Cycles", cyc.mean(axis=(0, 1)), "Kajiya", kaj.mean(axis=(0, 1)))
    assert np.allclose(kaj, cyc, atol=1e-4)


# --- projections ----------------------------------------------------------------------------------------------------

def _random_pixels(h, w, seed):
    rng = np.random.default_rng(seed)
    px = np.ones((h, w, 4))
    px[..., :3] = 0.1 + 0.8 * rng.random((h, w, 3))
    return px


def _projected(tmp_path, projection, blend=0.0, cycles_only=False):
    """A rotated UV sphere filling the frame, its Emission an Image Texture of ``projection`` over Generated
    (Sphere, Tube) or Object (Box) coordinates."""
    sc, plane = R.scene()
    bpy.data.objects.remove(plane)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0.5, 0.5, 0.0), rotation=(0.5, 0.3, 0.2),
                                         segments=48, ring_count=24)
    sphere = bpy.context.active_object
    tree, emission = R.emission_material(sphere)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = R.image("proj", _random_pixels(6, 12, 3))
    tex.interpolation, tex.projection, tex.projection_blend = 'Linear', projection, blend
    tree.links.new(coord.outputs["Object" if projection == 'BOX' else "Generated"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
    if cycles_only:
        return render_cycles(sc, tmp_path / "cycles_only.exr", 16, max_bounces=0)[..., :3]
    kaj, cyc = R.render_both(sc, tmp_path, samples=32)
    return kaj, cyc, render_cycles(sc, tmp_path / "cycles_seed.exr", 32, seed=7, max_bounces=0)[..., :3]


@pytest.mark.parametrize("projection,blend", [('SPHERE', 0.0), ('TUBE', 0.0), ('BOX', 0.0), ('BOX', 0.4)])
def test_projections_match_cycles(kajiya, tmp_path, projection, blend):
    """At Cycles' own noise (the box filter's footprint over texels and the silhouette, 32 spp): the mean error
    against Cycles within 1.5 x that of Cycles with another seed, the image mean within 1 %."""
    kaj, cyc, cyc_seed = _projected(tmp_path, projection, blend)
    assert cyc.max() > 0.3                                     # the sphere is in the frame
    err = np.abs(kaj - cyc).max(axis=2)
    floor = np.abs(cyc_seed - cyc).max(axis=2)
    print(projection, blend, "max", float(err.max()), "mean", float(err.mean()), "Cycles' own", float(floor.mean()))
    assert err.mean() < 1.5 * floor.mean() + 2e-4, (projection, blend, float(err.mean()), float(floor.mean()))
    assert abs(kaj.mean() / cyc.mean() - 1.0) < 1e-2


def test_projection_control_fails(kajiya, tmp_path):
    """Negative control: the comparison can tell Sphere from Tube and a blended Box from a hard one."""
    sphere = _projected(tmp_path, 'SPHERE', cycles_only=True)
    tube = _projected(tmp_path, 'TUBE', cycles_only=True)
    hard = _projected(tmp_path, 'BOX', 0.0, cycles_only=True)
    soft = _projected(tmp_path, 'BOX', 0.4, cycles_only=True)
    assert np.mean(np.abs(sphere - tube).max(axis=2) > 0.02) > 0.2
    assert np.mean(np.abs(hard - soft).max(axis=2) > 0.02) > 0.05


# --- UDIM tiles and sequences ---------------------------------------------------------------------------------------

def _save_png(pixels, path):
    h, w = pixels.shape[:2]
    img = bpy.data.images.new("save", w, h, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(pixels, np.float32).ravel())
    img.filepath_raw, img.file_format = str(path), 'PNG'
    img.save()
    bpy.data.images.remove(img)


def _plane_with(make_image, scale=1.0):
    sc, plane = R.scene()
    image = make_image()
    tree, emission = R.emission_material(plane)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (scale, scale, 1.0)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, 'Closest'
    tree.links.new(coord.outputs["UV"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], emission.inputs["Color"])
    return sc, tex


def test_udim_tiles_match_cycles(kajiya, tmp_path):
    """Tiles 1001, 1002 and 1011 of different sizes over UV x 2: each quadrant reads its tile; 1012 does not
    exist and reads magenta in both."""
    for number, (h, w, seed) in {1001: (4, 4, 1), 1002: (8, 4, 2), 1011: (2, 8, 3)}.items():
        _save_png(_random_pixels(h, w, seed), tmp_path / f"tiles.{number}.png")

    def make():
        img = bpy.data.images.load(str(tmp_path / "tiles.1001.png"))
        img.source = 'TILED'
        for number in (1002, 1011):
            if img.tiles.get(number) is None:
                img.tiles.new(tile_number=number)
        img.filepath = str(tmp_path / "tiles.<UDIM>.png")
        img.reload()
        assert sorted(t.number for t in img.tiles) == [1001, 1002, 1011]
        return img
    sc, _ = _plane_with(make, scale=2.0)
    kaj, cyc = R.render_both(sc, tmp_path, samples=4)
    err = np.abs(kaj - cyc).max(axis=2)
    print("udim max", float(err.max()), "mean", float(err.mean()))
    assert np.allclose(cyc[:16, 16:].mean(axis=(0, 1)), (1.0, 0.0, 1.0), atol=1e-3)     # tile 1012: magenta
    assert np.mean(err < 1e-4) > 0.99, float(err.max())
    # negative control: the first tile repeated over all quadrants (the UDIM ignored) does not match
    sc, tex = _plane_with(lambda: bpy.data.images.load(str(tmp_path / "tiles.1001.png"), check_existing=False),
                          scale=2.0)
    tex.extension = 'REPEAT'
    kaj_plain, _ = R.render_both(sc, tmp_path, samples=1)
    assert np.mean(np.abs(kaj_plain - cyc).max(axis=2) > 0.05) > 0.5


def test_image_sequence_matches_cycles(kajiya, tmp_path):
    """A three-frame sequence, the image user starting at scene frame 5 with offset 1, cyclic: scene frame 6 shows
    file 3, frame 8 wraps to file 2 (Blender's image-user rule)."""
    frames = {i: _random_pixels(4, 4, 10 + i) for i in (1, 2, 3)}
    for i, px in frames.items():
        _save_png(px, tmp_path / f"seq_{i:03d}.png")
    results = {}
    for scene_frame in (6, 8):
        def make():
            img = bpy.data.images.load(str(tmp_path / "seq_001.png"))
            img.source = 'SEQUENCE'
            return img
        sc, tex = _plane_with(make)
        user = tex.image_user
        user.frame_duration, user.frame_start, user.frame_offset, user.use_cyclic = 3, 5, 1, True
        sc.frame_set(scene_frame)
        results[scene_frame] = R.render_both(sc, tmp_path, samples=4)
    for scene_frame, (kaj, cyc) in results.items():
        err = np.abs(kaj - cyc).max(axis=2)
        print("sequence frame", scene_frame, "max", float(err.max()))
        assert np.mean(err < 1e-4) > 0.99, (scene_frame, float(err.max()))
    expected = {6: 3, 8: 2}
    for scene_frame, (_, cyc) in results.items():           # Cycles shows the file the rule names
        corner = srgb_to_linear(frames[expected[scene_frame]][0, 0, :3])       # bottom-left texel
        assert np.allclose(cyc[-1, 0], corner, atol=5e-3), (scene_frame, cyc[-1, 0], corner)
    # negative control: the two scene frames show different files
    assert np.abs(results[6][1] - results[8][1]).max() > 0.1

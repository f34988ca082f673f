"""Image Texture against Cycles on the flat-lit rig: alpha modes by which outputs are linked, colour spaces of byte
images (converted by Blender's OCIO), and a node without an image. Each case is also compared with a deliberately
wrong variant (negative control)."""
import bpy
import numpy as np
import pytest

import nodes_rig as R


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
def test_alpha_modes_match_cycles(kajiya, tmp_path, mode, outputs, request):
    if (mode == 'STRAIGHT' and outputs != "Alpha") or (mode == 'PREMUL' and bpy.app.version < (4, 5)):
        request.applymarker(pytest.mark.xfail(reason="known mismatch with Cycles (issue 12's closing note): 8-bit "
                                              "straight alpha (and premultiplied on 4.2) premultiplied in the "
                                              "wrong space; up to 5.7 % off", strict=False))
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
def test_byte_colour_spaces_match_cycles(kajiya, tmp_path, space, request):
    if space != 'Filmic Log':
        request.applymarker(pytest.mark.xfail(reason="known mismatch with Cycles (issue 12's closing note): 8-bit "
                                              "images in other colour spaces, 39-98 % of pixels within 1 %",
                                              strict=False))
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
    err = np.abs(kaj - cyc) / np.maximum(np.abs(cyc), 1e-2)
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

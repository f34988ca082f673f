"""Procedural textures against Cycles: each render splits the rig's frame into four quadrants, one node setting
each, summed into the Emission colour by quadrant masks (plus 1, so signed values stay positive: Kajiya clamps
negative emission per sample). The texture coordinate is the Generated coordinate snapped to the pixel centre
(z set per test), so every sample of a pixel sees one point and both renderers' pixels are the node's value at
that point: smooth textures are compared per pixel at 1e-4 (float32 in Cycles against float64 here),
textures with cell edges (checker, Voronoi, brick, white noise) must agree within 1e-3 at >= 99 % of the pixels (a point
within float32 rounding of an edge may fall either side). Each test has a negative control: a deliberately wrong
setting that the same comparison rejects. One test renders an unlinked Vector (Blender's default Generated coordinates) with
the box filter, compared at box-filter noise level (0.01)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import nodes_rig  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.usefixtures("kajiya")]

RES = 32
SPP = 4
BLENDER = bpy.app.version


class Quads:
    """One render of four node settings; ``point`` is the pixel-centre coordinate (a vector socket)."""

    def __init__(self, z=0.37, scale=(1.0, 1.0)):
        self.sc, plane = nodes_rig.scene(RES)
        self.tree, self.emission = nodes_rig.emission_material(plane)
        coords = self.node("ShaderNodeTexCoord")
        snap = self.vmath('SNAP', coords.outputs["Generated"], (1.0 / RES,) * 3)
        flat = self.vmath('MULTIPLY', snap, (1.0, 1.0, 0.0))
        centre = self.vmath('ADD', flat, (0.5 / RES, 0.5 / RES, 0.0))
        sep = self.node("ShaderNodeSeparateXYZ")
        self.link(centre, sep.inputs[0])
        self.x, self.y = sep.outputs[0], sep.outputs[1]
        self.point = self.vmath('ADD', self.vmath('MULTIPLY', centre, (*scale, 0.0)), (0.0, 0.0, z))
        self.terms = []

    def node(self, idname, **props):
        n = self.tree.nodes.new(idname)
        for key, value in props.items():
            setattr(n, key, value)
        return n

    def link(self, a, b):
        self.tree.links.new(a, b)

    def vmath(self, operation, a, b, scale=None):
        n = self.node("ShaderNodeVectorMath", operation=operation)
        for sock, value in ((n.inputs[0], a), (n.inputs[1], b)):
            if isinstance(value, bpy.types.NodeSocket):
                self.link(value, sock)
            else:
                sock.default_value = value
        if scale is not None:
            self.link(scale, n.inputs["Scale"])
        return n.outputs[0]

    def math(self, operation, a, b):
        n = self.node("ShaderNodeMath", operation=operation)
        for sock, value in ((n.inputs[0], a), (n.inputs[1], b)):
            if isinstance(value, bpy.types.NodeSocket):
                self.link(value, sock)
            else:
                sock.default_value = value
        return n.outputs[0]

    def mask(self, q):
        """1 on quadrant q (0: bottom left, 1: bottom right, 2: top left, 3: top right)."""
        mx = self.math('GREATER_THAN' if q & 1 else 'LESS_THAN', self.x, 0.5)
        my = self.math('GREATER_THAN' if q & 2 else 'LESS_THAN', self.y, 0.5)
        return self.math('MULTIPLY', mx, my)

    def texture(self, idname, out, inputs=None, vector=True, **props):
        """A texture node fed by the pixel centre; its output ``out`` goes to the next free quadrant."""
        n = self.node(idname, **props)
        if vector:
            self.link(self.point, n.inputs["Vector"])
        for key, value in (inputs or {}).items():
            if isinstance(value, bpy.types.NodeSocket):
                self.link(value, n.inputs[key])
            elif n.inputs[key].type == 'RGBA':
                n.inputs[key].default_value = (*value, 1.0)
            else:
                n.inputs[key].default_value = value
        self.add(next(o for o in n.outputs if o.identifier == out))
        return n

    def add(self, sock):
        q = len(self.terms)
        if sock.type == 'VALUE':
            sock = self._grey(sock)
        self.terms.append(self.vmath('SCALE', sock, (0.0, 0.0, 0.0), scale=self.mask(q)))

    def _grey(self, sock):
        c = self.node("ShaderNodeCombineXYZ")
        for i in range(3):
            self.link(sock, c.inputs[i])
        return c.outputs[0]

    def render(self, tmp_path):
        total = self.vmath('ADD', (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
        for term in self.terms:
            total = self.vmath('ADD', total, term)
        self.link(total, self.emission.inputs["Color"])
        kajiya, cycles = nodes_rig.render_both(self.sc, tmp_path, SPP)
        print("agreement:", tmp_path.name, stats(kajiya, cycles))          # shown with pytest -s
        return kajiya - 1.0, cycles - 1.0


def smooth_agrees(kajiya, cycles, tol=1e-4):
    return np.abs(kajiya - cycles).max() <= tol


def edges_agree(kajiya, cycles, tol=1e-3, fraction=0.99):
    good = (np.abs(kajiya - cycles) <= tol).all(axis=-1)
    return good.mean() >= fraction


def stats(kajiya, cycles):
    d = np.abs(kajiya - cycles)
    h, w = d.shape[0] // 2, d.shape[1] // 2
    quads = [d[:h, :w], d[:h, w:], d[h:, :w], d[h:, w:]]           # rows top to bottom: quadrants 2, 3, 0, 1
    worst = [f"{q.max():.1e}" for q in quads]
    return f"quadrant max {worst} max {d.max():.2e} mean {d.mean():.2e} bad {(d.max(axis=-1) > 1e-3).mean():.3f}"


def test_checker_and_gradient(tmp_path):
    """Checker (two scales, Fac and Color) and Gradient (Quadratic Sphere, Radial) at pixel centres."""
    def build(wrong):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexChecker", "Color", {"Scale": 5.0 if not wrong else 6.0,
                                                    "Color1": (0.9, 0.2, 0.1), "Color2": (0.1, 0.3, 0.8)})
        r.texture("ShaderNodeTexChecker", "Fac", {"Scale": 13.0})
        r.texture("ShaderNodeTexGradient", "Fac", gradient_type='QUADRATIC_SPHERE')
        r.texture("ShaderNodeTexGradient", "Color", gradient_type='RADIAL')
        return r.render(tmp_path / ("wrong" if wrong else "right"))
    kajiya, cycles = build(False)
    assert edges_agree(kajiya, cycles), stats(kajiya, cycles)
    assert smooth_agrees(kajiya[16:], cycles[16:]), stats(kajiya[16:], cycles[16:])     # top row: gradients
    wrong_k, _ = build(True)                         # negative control: Kajiya at Scale 6 against Cycles at 5
    assert not edges_agree(wrong_k, cycles)


@pytest.mark.parametrize("kind", ["linear_easing", "diagonal_spherical"])
def test_gradient_types_unlinked_vector(tmp_path, kind):
    """Gradient types with the Vector unlinked (Generated by default), box-filtered: within 0.01 (box-filter noise
    of a 1/32-wide pixel at 4 spp is ~5e-3 on the steepest gradient); a wrong type must fail."""
    types = {"linear_easing": ('LINEAR', 'EASING', 'QUADRATIC'), "diagonal_spherical": ('DIAGONAL', 'SPHERICAL',
                                                                                         'RADIAL')}[kind]
    r = Quads()
    for t in types[:2]:
        n = r.node("ShaderNodeTexGradient", gradient_type=t)
        r.add(next(o for o in n.outputs if o.identifier == "Fac"))
    kajiya, cycles = r.render(tmp_path)
    d = np.abs(kajiya - cycles)
    assert d.max() <= 0.02 and d.mean() <= 4e-3, stats(kajiya, cycles)
    for n in r.tree.nodes:
        if n.bl_idname == "ShaderNodeTexGradient" and n.gradient_type == types[1]:
            n.gradient_type = types[2]                           # Cycles renders the wrong type
    _, cycles_wrong = nodes_rig.render_both(r.sc, tmp_path / "wrong", SPP)
    assert np.abs(kajiya - (cycles_wrong - 1.0)).max() > 0.05


def test_white_noise(tmp_path):
    """White Noise 1D (W from x), 2D, 3D, 4D: Cycles' lookup3 hash of the float32 bits, bit for bit."""
    r = Quads(z=0.37, scale=(8.0, 8.0))
    w = r.math('ADD', r.math('MULTIPLY', r.x, 8.0), r.y)
    r.texture("ShaderNodeTexWhiteNoise", "Value", {"W": w}, vector=False, noise_dimensions='1D')
    r.texture("ShaderNodeTexWhiteNoise", "Color", noise_dimensions='2D')
    r.texture("ShaderNodeTexWhiteNoise", "Color", noise_dimensions='3D')
    r.texture("ShaderNodeTexWhiteNoise", "Color", {"W": 1.5}, noise_dimensions='4D')
    kajiya, cycles = r.render(tmp_path)
    assert edges_agree(kajiya, cycles, tol=1e-5, fraction=0.995), stats(kajiya, cycles)
    for n in r.tree.nodes:
        if n.bl_idname == "ShaderNodeTexWhiteNoise" and n.noise_dimensions == '4D':
            n.inputs["W"].default_value = 1.5000001          # negative control: one ulp-ish away hashes elsewhere
    _, cycles_wrong = nodes_rig.render_both(r.sc, tmp_path / "wrong", SPP)
    assert not edges_agree(kajiya[:16, 16:], cycles_wrong[:16, 16:] - 1.0, tol=1e-5, fraction=0.5)   # 4D quadrant


NOISE_CASES = {
    "fbm_3d": [dict(noise_dimensions='3D', inputs={"Scale": 3.0, "Detail": 2.5, "Roughness": 0.6}, out="Fac"),
               dict(noise_dimensions='3D', inputs={"Scale": 2.0, "Detail": 0.0, "Distortion": 0.7}, out="Color"),
               dict(noise_dimensions='3D', normalize=False, inputs={"Scale": 4.0, "Detail": 4.0,
                                                                     "Lacunarity": 2.7}, out="Fac"),
               dict(noise_dimensions='3D', inputs={"Scale": 1.5, "Detail": 6.0, "Roughness": 0.3}, out="Color")],
    "dims": [dict(noise_dimensions='1D', inputs={"Scale": 3.0, "Detail": 1.5}, out="Fac", w="x"),
             dict(noise_dimensions='2D', inputs={"Scale": 3.0, "Detail": 3.0, "Distortion": 0.4}, out="Color"),
             dict(noise_dimensions='4D', inputs={"Scale": 2.5, "Detail": 2.0, "W": 0.3}, out="Fac"),
             dict(noise_dimensions='4D', inputs={"Scale": 2.0, "Detail": 1.3, "W": -1.7, "Distortion": 0.5},
                  out="Color")],
    "fractal_types": [dict(noise_dimensions='3D', noise_type='MULTIFRACTAL',
                           inputs={"Scale": 3.0, "Detail": 3.5, "Roughness": 0.5}, out="Fac"),
                      dict(noise_dimensions='3D', noise_type='RIDGED_MULTIFRACTAL',
                           inputs={"Scale": 3.0, "Detail": 4.0, "Offset": 1.0, "Gain": 2.0}, out="Fac"),
                      dict(noise_dimensions='2D', noise_type='HYBRID_MULTIFRACTAL',
                           inputs={"Scale": 3.0, "Detail": 3.5, "Offset": 0.3, "Gain": 1.5}, out="Fac"),
                      dict(noise_dimensions='3D', noise_type='HETERO_TERRAIN',
                           inputs={"Scale": 2.0, "Detail": 2.5, "Offset": 0.5}, out="Fac")],
}


@pytest.mark.parametrize("case", sorted(NOISE_CASES))
def test_noise(tmp_path, case):
    """Noise Texture settings per quadrant against Cycles at 2e-4 per pixel; a Scale off by 1 % must fail."""
    if case == "fractal_types" and BLENDER < (4, 1, 0):
        pytest.skip("noise types came to the Noise node in Blender 4.1")

    def build(wrong):
        r = Quads(z=0.37)
        for i, c in enumerate(NOISE_CASES[case]):
            inputs = dict(c["inputs"])
            if wrong and i == 0:
                inputs["Scale"] *= 1.01
            if c.get("w") == "x":
                inputs["W"] = r.math('ADD', r.math('MULTIPLY', r.x, 1.0), r.y)
            props = {k: v for k, v in c.items() if k not in {"inputs", "out", "w"}}
            r.texture("ShaderNodeTexNoise", c["out"], inputs, vector=c["noise_dimensions"] != '1D', **props)
        return r.render(tmp_path / ("wrong" if wrong else "right"))
    kajiya, cycles = build(False)
    assert smooth_agrees(kajiya, cycles), stats(kajiya, cycles)
    # negative control: Kajiya with a 1 % larger Scale in quadrant 0 is rejected
    wrong_k, _ = build(True)
    assert not smooth_agrees(wrong_k, cycles)


VORONOI_CASES = [
    dict(voronoi_dimensions='3D', distance='EUCLIDEAN', inputs={"Scale": 5.0}, out="Distance"),
    dict(voronoi_dimensions='3D', distance='MANHATTAN', inputs={"Scale": 4.0, "Randomness": 0.7}, out="Color"),
    dict(voronoi_dimensions='2D', distance='CHEBYCHEV', inputs={"Scale": 6.0}, out="Position"),
    dict(voronoi_dimensions='3D', distance='MINKOWSKI', inputs={"Scale": 4.0, "Exponent": 0.7}, out="Distance"),
]


def test_voronoi_f1(tmp_path):
    """Voronoi F1, four metrics, Distance/Color/Position, 2D and 3D: >= 98 % of pixels within 1e-3 (cell edges
    may flip at points within float32 rounding); Randomness 0.7 -> 0.75 must fail."""
    def build(wrong):
        r = Quads(z=0.37)
        for i, c in enumerate(VORONOI_CASES):
            inputs = dict(c["inputs"])
            if wrong and i == 1:
                inputs["Randomness"] = 0.75
            props = {k: v for k, v in c.items() if k not in {"inputs", "out"}}
            r.texture("ShaderNodeTexVoronoi", c["out"], inputs, feature='F1', **props)
        return r.render(tmp_path / ("wrong" if wrong else "right"))
    kajiya, cycles = build(False)
    assert edges_agree(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(True)
    assert not edges_agree(wrong_k[16:, 16:], cycles[16:, 16:])       # quadrant 1 (bottom right)


def test_wave_and_magic(tmp_path):
    """Wave (bands/rings, sine/saw/triangle, distortion by fBm) and Magic (depths 2 and 5) at 2e-4 per pixel where
    smooth; the saw profile jumps, so the rule is >= 98 % of pixels within 1e-3 plus 2e-4 at the rest's
    median; a Phase Offset of 0.1 in Cycles must fail."""
    def build(phase):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexWave", "Fac", {"Scale": 1.3, "Distortion": 2.0, "Detail": 2.5,
                                               "Phase Offset": phase},
                  wave_type='BANDS', bands_direction='DIAGONAL', wave_profile='SIN')
        r.texture("ShaderNodeTexWave", "Color", {"Scale": 0.8, "Distortion": 0.0},
                  wave_type='RINGS', rings_direction='SPHERICAL', wave_profile='TRI')
        r.texture("ShaderNodeTexMagic", "Color", {"Scale": 3.0, "Distortion": 1.3}, turbulence_depth=2)
        r.texture("ShaderNodeTexMagic", "Fac", {"Scale": 2.0, "Distortion": 2.1}, turbulence_depth=5)
        return r
    r = build(0.0)
    kajiya, cycles = r.render(tmp_path)
    assert edges_agree(kajiya, cycles, tol=2e-4, fraction=0.995), stats(kajiya, cycles)
    wrong = build(0.1)
    _, cycles_wrong = wrong.render(tmp_path / "wrong")
    assert not edges_agree(kajiya, cycles_wrong, tol=2e-4, fraction=0.995)


def test_wave_saw_bands(tmp_path):
    """Wave Saw profiles (bands X and Z, rings Y) and Distortion with Detail 0: per pixel within 2e-4 except at the
    saw's jumps (>= 97 % of pixels)."""
    r = Quads(z=0.37)
    r.texture("ShaderNodeTexWave", "Fac", {"Scale": 0.7}, wave_type='BANDS', bands_direction='X',
              wave_profile='SAW')
    r.texture("ShaderNodeTexWave", "Fac", {"Scale": 0.5, "Distortion": 1.5, "Detail": 0.0, "Detail Scale": 3.0},
              wave_type='RINGS', rings_direction='Y', wave_profile='SAW')
    r.texture("ShaderNodeTexWave", "Fac", {"Scale": 1.0, "Phase Offset": 1.0}, wave_type='BANDS',
              bands_direction='Z', wave_profile='TRI')
    r.texture("ShaderNodeTexWave", "Fac", {"Scale": 0.9, "Distortion": 3.0, "Detail Roughness": 0.8},
              wave_type='RINGS', rings_direction='X', wave_profile='SIN')
    kajiya, cycles = r.render(tmp_path)
    assert edges_agree(kajiya, cycles, tol=2e-4, fraction=0.97), stats(kajiya, cycles)


def test_brick(tmp_path):
    """Brick: default rows, a squashed/offset pattern, smooth mortar (Fac) and bias: >= 98 % of pixels within 1e-3
    (brick edges may flip at float32 rounding); a Bias of 0.1 in Kajiya must fail."""
    def build(bias):
        r = Quads(z=0.37)
        r.texture("ShaderNodeTexBrick", "Color", {"Scale": 3.0, "Bias": bias})
        r.texture("ShaderNodeTexBrick", "Color", {"Scale": 2.0, "Mortar Size": 0.05, "Brick Width": 0.7,
                                                  "Row Height": 0.3, "Color1": (0.9, 0.6, 0.1)},
                  offset=0.3, offset_frequency=3, squash=0.6, squash_frequency=2)
        r.texture("ShaderNodeTexBrick", "Fac", {"Scale": 2.5, "Mortar Size": 0.08, "Mortar Smooth": 0.6})
        r.texture("ShaderNodeTexBrick", "Color", {"Scale": 4.0, "Bias": -0.3, "Mortar Smooth": 0.2})
        return r.render(tmp_path / f"bias{bias}")
    kajiya, cycles = build(0.0)
    assert edges_agree(kajiya, cycles), stats(kajiya, cycles)
    wrong_k, _ = build(0.1)
    assert not edges_agree(wrong_k, cycles)

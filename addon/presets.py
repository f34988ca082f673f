"""Sampling presets (scene.kajiya.preset): Preview, Production, Reference, and Custom, the artist's own values.

Picking a preset sets the values below. Editing any of them afterwards turns the preset into Custom, and the Custom
values are kept: picking a preset saves them first, picking Custom again brings them back, so switching presets
never loses an artist's settings silently. Seed, time limit and the image-level noise halt are never touched.

The tooltips quote each preset's time and error measured on the benchmark scenes by tools/bench/presets.py (which
writes docs/benchmarks/presets.md and preset_figures.json next to this file); nothing in them is guessed.
"""
import json
import pathlib

PRESETS = {
    'PREVIEW': dict(samples=64, max_bounces=4, use_adaptive_sampling=True, adaptive_threshold=0.1,
                    adaptive_min_samples=0, sample_clamp_direct=0.0, sample_clamp_indirect=10.0, light_samples=1,
                    estimator='PATH', sampling_pattern='SOBOL_BURLEY'),
    'PRODUCTION': dict(samples=512, max_bounces=8, use_adaptive_sampling=True, adaptive_threshold=0.03,
                       adaptive_min_samples=0, sample_clamp_direct=0.0, sample_clamp_indirect=0.0, light_samples=1,
                       estimator='PATH', sampling_pattern='SOBOL_BURLEY'),
    'REFERENCE': dict(samples=1024, max_bounces=32, use_adaptive_sampling=False, adaptive_threshold=0.01,
                      adaptive_min_samples=0, sample_clamp_direct=0.0, sample_clamp_indirect=0.0, light_samples=1,
                      estimator='PATH', sampling_pattern='SOBOL_BURLEY'),
}
KEYS = tuple(PRESETS['PREVIEW'])          # the settings a preset owns
LABELS = {'PREVIEW': "Preview", 'PRODUCTION': "Production", 'REFERENCE': "Reference", 'CUSTOM': "Custom"}
SUMMARY = {
    'PREVIEW': "Fast look: adaptive to 10 % noise, at most 64 samples, 4 bounces, indirect clamp 10 (biased dark)",
    'PRODUCTION': "Final frames: adaptive to 3 % noise, at most 512 samples, 8 bounces, no clamping",
    'REFERENCE': "Ground truth: 1024 samples everywhere, 32 bounces, no clamping, no adaptive stopping (unbiased)",
    'CUSTOM': "Your own values: kept when you pick a preset, and restored when you pick Custom again",
}
FIGURES_FILE = pathlib.Path(__file__).with_name("preset_figures.json")
DOC = "docs/benchmarks/presets.md"


def load_figures():
    """{preset: {scene: {"seconds": s, "relmse": e, ...}}} as last measured, or {} before the first bench run."""
    try:
        return json.loads(FIGURES_FILE.read_text()).get("presets", {})
    except (OSError, ValueError):
        return {}


def description(key, figures=None):
    """The tooltip of one preset: what it sets, and its measured seconds and relMSE on each benchmark scene."""
    figures = load_figures() if figures is None else figures
    text = SUMMARY[key]
    measured = figures.get(key, {})
    if measured:
        parts = [f"{scene} {m['seconds']:.0f} s, relMSE {m['relmse']:.2g}" for scene, m in sorted(measured.items())]
        text += ". Measured: " + "; ".join(parts)
    if key != 'CUSTOM':
        text += f" (measured time and error: {DOC})"
    return text


def enum_items():
    figures = load_figures()
    return tuple((key, LABELS[key], description(key, figures), i)
                 for i, key in enumerate(('PREVIEW', 'PRODUCTION', 'REFERENCE', 'CUSTOM')))


ITEMS = enum_items()                       # static: Blender keeps the strings
CUSTOM = len(ITEMS) - 1                    # the enum's integer value of 'CUSTOM'
_NAME_OF = {item[3]: item[0] for item in ITEMS}
_applying = False                          # a preset is being written: its own edits are not the artist's


def values(settings):
    return {key: getattr(settings, key) for key in KEYS}


def matches(settings, key):
    """True when the live values are exactly preset ``key``'s (floats to single precision, as RNA stores them)."""
    want = PRESETS[key]
    for name, value in values(settings).items():
        if isinstance(value, float):
            if abs(value - want[name]) > 1e-6 * max(1.0, abs(want[name])):
                return False
        elif value != want[name]:
            return False
    return True


def _write(settings, new_values):
    global _applying
    _applying = True
    try:
        for name, value in new_values.items():
            if name in KEYS:
                setattr(settings, name, value)
    finally:
        _applying = False


def get_preset(settings):
    return settings.get("preset_value", CUSTOM)


def set_preset(settings, value):
    """Enum setter: leaving Custom saves the artist's values, entering Custom restores them, a preset applies."""
    old = settings.get("preset_value", CUSTOM)
    if old == CUSTOM and value != CUSTOM:
        settings["custom_values"] = json.dumps(values(settings))
    settings["preset_value"] = value
    if value == CUSTOM:
        saved = settings.get("custom_values")
        if saved:
            _write(settings, json.loads(saved))
    else:
        _write(settings, PRESETS[_NAME_OF[value]])


def edited(settings, context=None):
    """Update callback of every preset-owned setting: a change by the artist makes the preset Custom (the live
    values are then the Custom ones)."""
    if _applying:
        return
    current = settings.get("preset_value", CUSTOM)
    if current != CUSTOM and not matches(settings, _NAME_OF[current]):
        settings["preset_value"] = CUSTOM

"""Lights for next-event estimation. Each module pairs a sample routine with the pdf of the same measure.

    mesh_emitters.py  emissive triangles (any material with emission), chosen by power, points uniform by area
    light_set.py      Blender's light objects as one record of arrays, in Cycles' radiometric units
    point.py          point and spot lights (delta, sphere, or Soft Falloff disk; spot smoothstep mask)
    sun.py            distant light (delta, or a cone of the sun's angle)
    area.py           square, rectangle, disk and ellipse area lights, one-sided, with spread
    analytic.py       dispatch over light_set kinds: sample_li, pdf_li, intersect, escaped_radiance
    world.py          constant background, or an equirectangular image importance-sampled by luminance
    selection.py      one table over all of them: which light a vertex samples, and every MIS pdf

Adding a light kind: a module here with sample/pdf (and intersect if rays can hit it), its kind in light_set.py and
analytic.py, the exporter mapping in addon/export/lights.py, a closed-form test and a chi-square test in
tests/core/test_lights.py, and a Cycles reference scene in blend_scenes/build_light_scenes.py.
"""

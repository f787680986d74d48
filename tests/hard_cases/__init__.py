"""The catalogue of hard cases (docs/hard-cases.md), shared by the evaluator-side and Blender-side
tests.

- ``catalogue``: one builder function per case, each returning a :class:`catalogue.HardCase`
  whose ``scene(mode)`` is a pure :class:`blender_phong.scene.Scene`; cases that are about
  Blender's own processing (quads and n-gons, sharp edges, subdivision, custom normals) also
  carry a ``blender`` spec the Blender runner turns into bpy data.
- ``reference``: an independent numpy.longdouble ray caster and formula for sampled pixels.
- ``checks``: what every case must show (finite, bounds, reference agreement).
- ``report``: collects measured figures, writes ``out/test/hard_cases_<pyver>.json`` and prints
  the counts at the end of the run.
- ``render_cases``: the bpy-side script (builds each case, renders every variant).
- ``make_doc``: writes ``docs/hard-cases.md`` from the catalogue and a run's JSON.

Pure modules only here, except ``render_cases`` (run in a bpy child process).
"""

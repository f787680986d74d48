"""Phong Study's accuracy-versus-time bench: what accuracy costs in time, for flat, Gouraud and
per-pixel Phong shading, against the exact sphere (docs/accuracy-vs-time.md).

An application on top of the pure core, kept out of it (and out of the extension's wheel): it
depends on ``blender_phong``, never the reverse.

- ``plan``: the sweep's defaults, the command line, :class:`plan.Plan`;
- ``scenes``: the tessellated sphere and the GI box, as pure scenes;
- ``metrics``: exact-sphere ground truth, error metrics, equal-error table, sanity checks;
- ``runner``: Blender jobs (one warm bpy process per configuration), evaluator cells, extras;
- ``report``: CSV, JSON, Markdown and the printed summary; ``plots``: the PNG plots;
- ``cli``: ``blender-phong bench`` / ``python -m phong_bench``;
- ``blender_worker``: the Blender side, run in a bpy child process (the one module that
  imports bpy).
"""

"""The ``blender-phong`` command line: the core's verbs (``blender_phong.cli``) and the ones that
drive Blender (render, the classroom demos, bench, the handout of a .blend), with the Blender
child processes they start (:mod:`phong_cli.blender_runner`).

The layer above the core: it depends on ``blender_phong`` and starts the add-on
(``phong_study``) and the bench (``phong_bench``) in child processes by module name; none of
them imports it, and it ships with the repository, not in the extension (docs/architecture.md).
"""

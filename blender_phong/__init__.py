"""Phong Study's pure core: the lecture's transform chain, lighting model and shading modes,
a numpy rasteriser, and the comparison of Blender renders against the formula.

Never imports bpy (see docs/architecture.md); OpenImageIO is imported lazily by
:mod:`blender_phong.imageio` only.
"""

#: The project's version, its one home: pyproject.toml reads it (setuptools' ``attr``), and
#: tools/build_extension.py writes it into the extension's manifest and its wheel's name.
__version__ = "0.1.0"
SCHEMA_VERSION = 1

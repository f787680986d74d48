"""Material builders: ``build_study(obj, material, scene)`` turns ``material.phong_study`` into a
node tree (and the object's "Phong Study" modifier where its modes need one).

Backends: 'NODES' (shader + geometry nodes, Cycles and EEVEE) and 'OSL' (Cycles only, written
in osl_builder.py). Both light the material with ``livelinks.study_lights(scene)``.
"""

from blender_phong import variants

from .. import livelinks
from . import geometry


def build_study(obj, material, scene):
    """(Re)build ``material`` for ``obj`` from its study settings; returns the node tree.

    The object's "Phong Study" modifier is rebuilt from *all* its slots' study materials (each
    face lit with its own material's coefficients), so rebuilding one material never leaves the
    others' faces with stale or foreign data; it is removed when the object has no node-backend
    study material and no per-pixel OSL one (OSL Phong reads its corner normals).

    Raises ValueError naming the setting when the combination cannot be built.
    """
    settings = material.phong_study
    lights = livelinks.study_lights(scene)
    if settings.backend.lower() not in variants.BACKEND_NAMES:
        raise ValueError(f"material '{material.name}': unknown backend {settings.backend!r}")
    if settings.shading_mode.lower() not in variants.MODE_NAMES:
        raise ValueError(f"material '{material.name}': unknown shading mode "
                         f"{settings.shading_mode!r}")
    # First, so a refusal (not a mesh) comes before the material's tree is touched.
    if obj.type == "MESH" or geometry.needs_modifier(obj, material):
        geometry.rebuild(obj, scene, lights, material)
    if settings.backend == "OSL":
        # Imported here so the node backend works even where the OSL part is not installed.
        from .osl_builder import build_osl

        return _built(material, lights, build_osl(obj, material, scene, lights))
    mode = settings.shading_mode
    if mode == "PHONG":
        from . import nodes_phong as builder
    elif mode == "GOURAUD":
        from . import nodes_gouraud as builder
    elif mode == "FLAT":
        from . import nodes_flat as builder
    else:
        raise ValueError(f"material '{material.name}': unknown shading mode {mode!r}")
    return _built(material, lights, builder.build(obj, material, scene, lights))


def _built(material, lights, tree):
    """Record which lights ``material`` was built for (``livesync.sync_study_lights`` compares
    it with the scene's) and return ``tree``."""
    signature = livelinks.light_signature(lights)
    if material.phong_study.light_set != signature:
        material.phong_study.light_set = signature
    return tree

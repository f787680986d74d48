"""Material builders: ``build_study(obj, material, scene)`` turns ``material.phong_study`` into a
node tree (and, for flat and Gouraud, the object's "Phong Study" modifier).

Backends: 'NODES' (shader + geometry nodes, Cycles and EEVEE) and 'OSL' (Cycles only, written
in osl_builder.py). Both light the material with ``livelinks.study_lights(scene)``.
"""

from .. import livelinks


def build_study(obj, material, scene):
    """(Re)build ``material`` for ``obj`` from its study settings; returns the node tree.

    Raises ValueError naming the setting when the combination cannot be built.
    """
    settings = material.phong_study
    lights = livelinks.study_lights(scene)
    if settings.backend == "OSL":
        # Imported here so the node backend works even where the OSL part is not installed.
        from .osl_builder import build_osl

        return build_osl(obj, material, scene, lights)
    if settings.backend != "NODES":
        raise ValueError(f"material '{material.name}': unknown backend {settings.backend!r}")
    mode = settings.shading_mode
    if mode == "PHONG":
        from . import nodes_phong as builder
    elif mode == "GOURAUD":
        from . import nodes_gouraud as builder
    elif mode == "FLAT":
        from . import nodes_flat as builder
    else:
        raise ValueError(f"material '{material.name}': unknown shading mode {mode!r}")
    return builder.build(obj, material, scene, lights)

"""The study's variants, named once: shading modes, material backends and render engines.

Each choice has the lower-case name the command lines and scene.json use (``"flat"``), the
upper-case identifier of the add-on's Blender enums (``"FLAT"``), the label the UI shows and a
description (the enum's tooltip). The add-on builds its EnumProperty items from these tables,
the CLI its ``--mode/--backend/--engine`` choices, the bench its configurations.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Choice:
    name: str
    label: str
    description: str

    @property
    def ident(self):
        """The Blender enum identifier: the name in upper case."""
        return self.name.upper()


MODES = (
    Choice("flat", "Flat · per triangle",
           "Evaluate the formula once per triangle, at its centroid with the face normal"),
    Choice("gouraud", "Gouraud · per vertex",
           "Evaluate the formula once per corner with its corner normal and interpolate the "
           "colours"),
    Choice("phong", "Phong · per pixel",
           "Interpolate the normals and evaluate the formula at every pixel"),
)

BACKENDS = (
    Choice("nodes", "Nodes", "Shader and Geometry nodes: Cycles and EEVEE, live in the viewport"),
    Choice("osl", "OSL", "The formula as an Open Shading Language script: Cycles on the CPU only"),
)

ENGINES = (
    Choice("cycles", "Cycles", "Render studies with Cycles (CPU), verified within 1e-4"),
    Choice("eevee", "EEVEE", "Render studies with EEVEE (half-float film), verified within 2e-3"),
)

#: The specular models: how the specular term measures closeness to the mirror direction
#: (blender_phong.lighting evaluates both; scene.json's ``specular_model``).
SPECULAR_MODELS = (
    Choice("phong", "Phong", "Specular term k_s · max(R·e, 0)^p with R the light direction "
           "mirrored about the normal"),
    Choice("blinn", "Blinn-Phong", "Specular term k_s · max(n·h, 0)^p with h the half vector of "
           "the light and eye directions"),
)

MODE_NAMES = tuple(c.name for c in MODES)
BACKEND_NAMES = tuple(c.name for c in BACKENDS)
ENGINE_NAMES = tuple(c.name for c in ENGINES)
SPECULAR_MODEL_NAMES = tuple(c.name for c in SPECULAR_MODELS)

#: The formula's three terms, in the order of its sum, the AOVs and ``lighting.Terms``.
TERMS = ("ambient", "diffuse", "specular")

#: The built-in Blender scenes of ``blender-phong render --demo NAME`` (the add-on's headless
#: entry builds them in bpy; ``blender_phong.demo`` holds the evaluator's own scenes).
RENDER_DEMOS = ("sphere",)

#: The engines each backend renders in: OSL runs in Cycles' CPU shading system only.
BACKEND_ENGINES = {"nodes": ("cycles", "eevee"), "osl": ("cycles",)}

#: Every (backend, engine) pair a study can render with, engine by engine:
#: nodes/cycles, osl/cycles, nodes/eevee.
CONFIGS = tuple((b, e) for e in ENGINE_NAMES for b in BACKEND_NAMES if e in BACKEND_ENGINES[b])


#: Blender's render-engine identifier (``scene.render.engine``) of each study engine, by the
#: Blender release that names it: EEVEE is ``BLENDER_EEVEE_NEXT`` in 4.2-4.5 and
#: ``BLENDER_EEVEE`` from 5.0 (measured with the bpy 4.5 and 5.3 wheels).
_BLENDER_ENGINE_IDS = {"cycles": ((0, 0, 0), "CYCLES"),
                       "eevee": ((5, 0, 0), "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT")}


def blender_engine_id(engine, version):
    """``scene.render.engine`` for study engine ``engine`` (either spelling) in Blender
    ``version`` (a tuple such as ``bpy.app.version``)."""
    entry = _BLENDER_ENGINE_IDS[engine.lower()]
    since, newer = entry[0], entry[1]
    return newer if tuple(version) >= since or len(entry) == 2 else entry[2]


def engine_of(blender_engine):
    """The study engine (``"cycles"`` / ``"eevee"``) that Blender's ``scene.render.engine``
    value renders with, or None for an engine the study does not render in (Workbench, an
    add-on's engine)."""
    for name, entry in _BLENDER_ENGINE_IDS.items():
        if blender_engine in entry[1:]:
            return name
    return None


def enum_items(choices):
    """``(identifier, label, description)`` tuples for a Blender EnumProperty."""
    return tuple((c.ident, c.label, c.description) for c in choices)


def label(choices, name):
    """The UI label of ``name`` (either spelling: ``"flat"`` or ``"FLAT"``)."""
    for c in choices:
        if c.name == name.lower():
            return c.label
    raise KeyError(name)


def renders_in(backend, engine):
    """Whether ``backend`` runs in ``engine`` (either spelling)."""
    return engine.lower() in BACKEND_ENGINES[backend.lower()]

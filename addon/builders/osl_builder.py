"""The OSL backend: the lecture's formula as an Open Shading Language shader (Cycles, CPU only).

OSL cannot see the scene's lights, so the shader is generated per material with one light block
per light; each light's position, rotation, colour and intensity are shader parameters, wired to
the live light data by drivers (``livelinks``: SUM drivers and simple expressions, which Blender
evaluates without Python; attenuation is a constant, rebuilt when it changes). The readable
templates are shipped in ``addon/osl/``: ``phong_study_lib.osl`` (the formula's functions) and
one main body per shading mode. The generated text is stored as an internal text datablock and
run by a Script node (mode INTERNAL) → Emission, with the three terms also written to the AOVs
``ambient``, ``diffuse``, ``specular``.

"The generated shader holds only what the scene calls for": a term whose coefficient is zero is
left out (and with it the code and parameters only it used), the exponent's pow is left out for
p = 0 (x⁰ = 1), a light gets exactly the code its type and attenuation need, and only the
header functions the body calls are copied in.

What a shading point cannot see: Gouraud needs all three corner normals of its triangle, so a
geometry-nodes modifier ("Phong Study OSL", group "Phong Study OSL prep") triangulates the mesh
and stores per face the object-space corner positions and normals in corner order. Flat needs
only the triangle's corners, which Cycles gives as ``geom:trianglevertices``. Phong reads the
unit world corner normals the object's "Phong Study" modifier stores as a float32 corner
attribute (``geometry.rebuild``, run by ``build_study`` before this builder), not Cycles' N,
which 5.x interpolates at reduced precision.
"""

import contextlib
import os
import shutil
import sys
import tempfile

import bpy

from .. import livelinks
from .common import (
    NORMAL_ATTRIBUTE,
    TERMS,
    light_attenuation,
    new_material_tree,
    present_terms,
    set_triangulate_methods,
)
from .osl_source import COEFFICIENT, OUTPUTS, generate_source

#: The geometry-nodes modifier and node group the Gouraud shader reads its corners from. Distinct
#: from the node backend's "Phong Study" modifier so the two never overwrite each other.
MODIFIER_NAME = "Phong Study OSL"
PREP_GROUP_NAME = "Phong Study OSL prep"

#: FACE-domain FLOAT_VECTOR attributes the prep group writes (object space, triangle corner order).
CORNER_POSITION_ATTRIBUTES = ("phong_study_p0", "phong_study_p1", "phong_study_p2")
CORNER_NORMAL_ATTRIBUTES = ("phong_study_n0", "phong_study_n1", "phong_study_n2")

#: The Script node's name in a study material (``values`` sets its inputs).
SCRIPT_NODE = "Phong Study OSL"

#: Prefix of the generated shader text datablocks (one per material).
TEXT_PREFIX = "Phong Study OSL "

class OSLBuildError(RuntimeError):
    """The OSL material cannot be built; the message names the material and what to do."""


# --- Blender side ------------------------------------------------------------------------------

def _light_spec(light_obj):
    return {"name": light_obj.name, "type": light_obj.data.type,
            "attenuation": light_attenuation(light_obj.data) is not None}


def _shader_text(material, source):
    """The material's internal text datablock, created or overwritten with ``source``."""
    name = TEXT_PREFIX + material.name
    text = bpy.data.texts.get(name)
    if text is None or text.library is not None:
        text = bpy.data.texts.new(name)
    text.clear()
    text.write(source)
    return text


class _CapturedOutput:
    """Collect what C code writes to stdout/stderr (the OSL compiler reports errors there)."""

    def __enter__(self):
        sys.stdout.flush()
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile(mode="w+b")
        self._saved = [os.dup(1), os.dup(2)]
        os.dup2(self._file.fileno(), 1)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(self._saved[0], 1)
        os.dup2(self._saved[1], 2)
        for fd in self._saved:
            os.close(fd)
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        self._file.close()
        return False


@contextlib.contextmanager
def _private_tempdir():
    """Cycles compiles an internal script to a temporary .oso it never removes (its
    ``update_script_node`` deletes the file only for external scripts): every compile would leave
    one in the user's temp folder. Point Python's tempfile at a folder of our own meanwhile and
    remove it afterwards."""
    folder = tempfile.mkdtemp(prefix="phong-study-osl-")
    saved = tempfile.tempdir
    tempfile.tempdir = folder
    try:
        yield folder
    finally:
        tempfile.tempdir = saved
        shutil.rmtree(folder, ignore_errors=True)


def compile_script_node(node, material_name):
    """Compile the Script node's internal text and create its sockets; raise OSLBuildError with
    the compiler's own messages when it fails."""
    try:
        import oslquery  # noqa: F401  (Cycles' socket update needs it)
        from cycles import osl as cycles_osl
    except ImportError as exc:
        raise OSLBuildError(
            f"Phong Study: cannot compile the OSL shader of material '{material_name}': "
            f"{exc}. With the bpy wheel, put Blender's bundled site-packages on sys.path before "
            "`import bpy` (phong_cli.blender_runner does this)") from exc
    reports = []

    def report(kind, message):
        reports.append((next(iter(kind)), message))

    with _CapturedOutput() as captured, _private_tempdir():
        ok = cycles_osl.update_script_node(node, report)
    errors = [m for k, m in reports if k == "ERROR"]
    missing = [name for name in OUTPUTS if name not in node.outputs]
    if not ok or errors or missing:
        detail = captured.text.strip() or "; ".join(errors) or f"no outputs {missing}"
        raise OSLBuildError(
            f"Phong Study: the OSL shader of material '{material_name}' did not compile "
            f"(text '{node.script.name}'): {detail}")


def _set_color(socket, rgb):
    socket.default_value = (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _wire_light(node, i, light_obj):
    """Initial values and drivers from ``light_obj`` into the Script node's L{i}_ sockets."""
    pre = f"L{i}_"
    data = light_obj.data
    mw = light_obj.matrix_world
    inputs = node.inputs
    if pre + "position" in inputs:
        inputs[pre + "position"].default_value = mw.to_translation()
        livelinks.drive_location(inputs[pre + "position"], "default_value", light_obj)
    if pre + "rotation" in inputs:
        inputs[pre + "rotation"].default_value = mw.to_euler("XYZ")
        livelinks.drive_rotation_euler(inputs[pre + "rotation"], "default_value", light_obj)
    _set_color(inputs[pre + "color"], livelinks.study_color(data))
    livelinks.drive_light_color(inputs[pre + "color"], "default_value", light_obj)
    inputs[pre + "intensity"].default_value = livelinks.study_intensity(data)
    livelinks.drive_light_intensity(inputs[pre + "intensity"], "default_value", light_obj)
    if pre + "attenuation" in inputs:
        # A constant, as in the node backend: changing attenuation rebuilds the material
        # (its property update), and a saved study reads no property of the extension's.
        inputs[pre + "attenuation"].default_value = light_attenuation(data)


def _build_tree(material, text, settings, terms, lights):
    tree = new_material_tree(material)
    script = tree.nodes.new("ShaderNodeScript")
    script.name = script.label = SCRIPT_NODE
    script.mode = "INTERNAL"
    script.script = text
    script.location = (0.0, 0.0)
    compile_script_node(script, material.name)

    for term in terms:
        _set_color(script.inputs[COEFFICIENT[term]], getattr(settings, term))
    if "exponent" in script.inputs:
        script.inputs["exponent"].default_value = float(settings.exponent)
    for i, light_obj in enumerate(lights):
        _wire_light(script, i, light_obj)
    # Gouraud's corners, Phong's corner normal: Attribute nodes are how Cycles learns which
    # attributes to export.
    for k, name in enumerate(CORNER_POSITION_ATTRIBUTES + CORNER_NORMAL_ATTRIBUTES
                             + (NORMAL_ATTRIBUTE,)):
        if name in script.inputs:
            attr = tree.nodes.new("ShaderNodeAttribute")
            attr.attribute_type = "GEOMETRY"
            attr.attribute_name = name
            attr.location = (-250.0, -120.0 * k)
            tree.links.new(attr.outputs["Vector"], script.inputs[name])

    emission = tree.nodes.new("ShaderNodeEmission")
    emission.location = (300.0, 100.0)
    emission.inputs["Strength"].default_value = 1.0
    tree.links.new(script.outputs["Color"], emission.inputs["Color"])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (500.0, 100.0)
    output.target = "CYCLES"
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    for k, term in enumerate(TERMS):
        aov = tree.nodes.new("ShaderNodeOutputAOV")
        aov.aov_name = term
        aov.label = f"AOV {term}"
        aov.location = (300.0, -100.0 - 120.0 * k)
        tree.links.new(script.outputs[term], aov.inputs["Color"])
    return tree


# --- geometry nodes: the corners a Gouraud shading point cannot see ---------------------------

def prep_node_group():
    """The shared geometry-node group: triangulate (quads FIXED, n-gons CLIP: the triangles Cycles
    renders are then the evaluated mesh's loop triangles), then store per face the object-space
    position and corner normal of each of its 3 corners, in corner order."""
    group = bpy.data.node_groups.get(PREP_GROUP_NAME)
    if group is None or group.bl_idname != "GeometryNodeTree" or group.library is not None:
        group = bpy.data.node_groups.new(PREP_GROUP_NAME, "GeometryNodeTree")
    group.nodes.clear()
    group.interface.clear()
    group.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = group.nodes, group.links
    gin = nodes.new("NodeGroupInput")
    gin.location = (-600, 0)
    tri = nodes.new("GeometryNodeTriangulate")
    tri.location = (-400, 0)
    set_triangulate_methods(tri)
    links.new(gin.outputs[0], tri.inputs["Mesh"])
    position = nodes.new("GeometryNodeInputPosition")
    position.location = (-400, -200)
    normal = nodes.new("GeometryNodeInputNormal")
    normal.location = (-400, -300)
    # The true corner normals (sharp edges, custom normals), not the legacy face/vertex mix.
    normal.legacy_corner_normals = False

    geometry = tri.outputs["Mesh"]
    x = -200
    for k in range(3):
        corner = nodes.new("GeometryNodeCornersOfFace")
        corner.location = (x, -400)
        # Equal weights keep the face's own corner order, so Sort Index k is its k-th corner.
        corner.inputs["Sort Index"].default_value = k
        for field, names in ((position, CORNER_POSITION_ATTRIBUTES),
                             (normal, CORNER_NORMAL_ATTRIBUTES)):
            sample = nodes.new("GeometryNodeSampleIndex")
            sample.data_type = "FLOAT_VECTOR"
            sample.domain = "CORNER"
            sample.location = (x, -200)
            links.new(tri.outputs["Mesh"], sample.inputs["Geometry"])
            links.new(field.outputs[0], sample.inputs["Value"])
            links.new(corner.outputs["Corner Index"], sample.inputs["Index"])
            store = nodes.new("GeometryNodeStoreNamedAttribute")
            store.data_type = "FLOAT_VECTOR"
            store.domain = "FACE"
            store.location = (x + 200, 0)
            store.inputs["Name"].default_value = names[k]
            links.new(geometry, store.inputs["Geometry"])
            links.new(sample.outputs["Value"], store.inputs["Value"])
            geometry = store.outputs["Geometry"]
            x += 400
    gout = nodes.new("NodeGroupOutput")
    gout.location = (x, 0)
    links.new(geometry, gout.inputs[0])
    return group


def ensure_prep_modifier(obj):
    """The object's "Phong Study OSL" modifier running :func:`prep_node_group`, last in the stack
    (so it sees the other modifiers' result). Returns the modifier."""
    group = prep_node_group()
    mod = obj.modifiers.get(MODIFIER_NAME)
    if mod is not None and mod.type != "NODES":
        raise OSLBuildError(
            f"Phong Study: object '{obj.name}' has a {mod.type.lower()} modifier named "
            f"'{MODIFIER_NAME}': rename it, the OSL backend needs that name for its own modifier")
    if mod is None:
        mod = obj.modifiers.new(MODIFIER_NAME, "NODES")
    mod.node_group = group
    return mod


def remove_prep_modifier(obj):
    """Remove the prep modifier from ``obj`` if it has one (modes other than Gouraud)."""
    mod = obj.modifiers.get(MODIFIER_NAME)
    if mod is not None and mod.type == "NODES" and mod.node_group is not None \
            and mod.node_group.name.startswith(PREP_GROUP_NAME):
        obj.modifiers.remove(mod)


# --- entry -------------------------------------------------------------------------------------

def build_osl(obj, material, scene, lights):
    """(Re)build ``material`` as an OSL study material for ``obj`` in ``scene``.

    obj : the mesh object the material is on (Gouraud adds the prep modifier to it)
    material : its study material; parameters from ``material.phong_study``
    scene : the scene (its settings are not changed: see render_settings)
    lights : ``livelinks.study_lights(scene)``, one light block each, in this order
    Returns the generated shader text datablock. Raises OSLBuildError (a clear message) when the
    shader cannot be built.
    """
    settings = material.phong_study
    mode = settings.shading_mode
    terms = present_terms(settings, len(lights))
    exponent_zero = float(settings.exponent) == 0.0
    specs = [_light_spec(ob) for ob in lights]
    source = generate_source(mode, terms, settings.specular_model, exponent_zero, specs,
                             title=f"material '{material.name}'")
    text = _shader_text(material, source)
    # OSL runs only in Cycles' CPU shading system: render_settings switches it on for study
    # renders (and puts the user's setting back); the builder leaves the scene's settings alone.
    if mode == "GOURAUD":
        ensure_prep_modifier(obj)
    else:
        remove_prep_modifier(obj)
    _build_tree(material, text, settings, terms, lights)
    return text

"""Bad input through the operators: a clear error naming the object and what to do, and the
file exactly as it was. (Blender raises RuntimeError from bpy.ops when an operator reports an
ERROR, so the harness's call() returns (None, message); FINISHED would come back as a set.)"""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

SCRIPT = r'''
import bmesh, os, sys
tmp = sys.argv[1]
scene = standard_scene()
# Objects the study must refuse.
link(bpy.data.objects.new("Empty", None))
curve = bpy.data.curves.new("CurveData", "CURVE")
curve.splines.new("BEZIER")
link(bpy.data.objects.new("Curve", curve))
link(bpy.data.objects.new("Text", bpy.data.curves.new("TextData", "FONT")))
wire = bpy.data.meshes.new("WireMesh")
wire.from_pydata([(0, 0, 0), (1, 0, 0)], [(0, 1)], [])
link(bpy.data.objects.new("Wire", wire))
# A mesh object linked from a library file.
lib_path = os.path.join(tmp, "lib.blend")
lib_ob = mesh_object("LibCube")
bpy.data.libraries.write(lib_path, {lib_ob, lib_ob.data})
bpy.data.objects.remove(lib_ob)
with bpy.data.libraries.load(lib_path, link=True) as (src, dst):
    dst.objects = ["LibCube"]
link(dst.objects[0])
results = {}


def case(name, op, setup=None, selection=(), **kw):
    if setup is not None:
        setup()
    select(*selection)
    before = fingerprint()
    res, err = call(op, **kw)
    results[name] = {"res": res, "err": err, "diff": diff(before, fingerprint())}


A = bpy.ops.phong.apply_study
case("no_selection", A)
case("empty", A, selection=("Empty",))
case("curve", A, selection=("Curve",))
case("text", A, selection=("Text",))
case("no_faces", A, selection=("Wire",))
case("linked", A, selection=("LibCube",))
case("mixed", A, selection=("Sphere", "Empty"))  # one bad object: nothing is applied
case("restore_not_applied", bpy.ops.phong.restore, selection=("Sphere",))
case("render_no_study", bpy.ops.phong.render_study)

# From here the Sphere shows the study; each render-side check runs on a valid setup but one.
case("render_unstudied_mesh", bpy.ops.phong.render_study,
     setup=lambda: (select("Sphere"), call(A)))
for name in ("Box", "Bare", "Twin1", "Twin2", "Wire", "LibCube", "Text"):
    bpy.data.objects[name].hide_render = True
select("Sphere")
call(A)
st = scene.phong_study
st.output_dir = os.path.join(tmp, "out")
R, V, C = bpy.ops.phong.render_study, bpy.ops.phong.verify, bpy.ops.phong.render_comparison
cam = scene.camera
def no_camera(): scene.camera = None
def camera_back(): scene.camera = cam
for op, tag in ((R, "render"), (V, "verify"), (C, "compare")):
    case(f"{tag}_no_camera", op, setup=no_camera)
    camera_back()
area = light("Panel", "AREA", (0.0, 0.0, 3.0))
case("area_light", R)
area.hide_render = True
spot = light("Beam", "SPOT", (0.0, 0.0, 3.0))
case("spot_light", V)
spot.hide_render = True
mat = bpy.data.materials["Red · Phong Study"]
def osl_eevee():
    mat.phong_study.backend = "OSL"
    st.engine = "EEVEE"
case("osl_eevee", V, setup=osl_eevee)
mat.phong_study.backend, st.engine = "NODES", "CYCLES"
blocker = os.path.join(tmp, "a_file")
open(blocker, "w").close()
def unwritable(): st.output_dir = os.path.join(blocker, "sub")
case("unwritable", R, setup=unwritable)
def relative(): st.output_dir = "//phong_study/"
case("relative_unsaved", C, setup=relative)
st.output_dir = os.path.join(tmp, "out")
def nan_exponent():
    mat.phong_study["exponent"] = float("nan")  # as a script could, bypassing the update
case("nan_exponent", R, setup=nan_exponent)
mat.phong_study["exponent"] = 32.0
# docs/bad-input.md, "Round two": refused before the render, by the same preflight as the CLI's
def samples(): st.aa_samples = 3
case("aa_samples_not_square", R, setup=samples)
st.aa_samples = 1
def tolerance():
    st.use_engine_tolerance = False
    st.tolerance = 0.0
case("tolerance_zero", V, setup=tolerance)
st.use_engine_tolerance = True
grove_set = bpy.data.collections.new("Trees")
grove_set.objects.link(mesh_object("Trunk"))
bpy.context.scene.collection.objects.unlink(bpy.data.objects["Trunk"])
grove = link(bpy.data.objects.new("Grove", None))
grove.instance_type, grove.instance_collection = "COLLECTION", grove_set
case("collection_instance", R)
grove.hide_render = True
sphere = bpy.data.objects["Sphere"]
def squash(): sphere.scale = (1.0, 0.0, 1.0)
case("zero_scale", C, setup=squash)
sphere.scale = (1.0, 1.0, 1.0)
def catcher(): sphere.is_shadow_catcher = True
case("shadow_catcher", V, setup=catcher)
sphere.is_shadow_catcher = False
only = bpy.data.collections.new("OnlyThese")
def linking(): bpy.data.objects["Lamp"].light_linking.receiver_collection = only
case("light_linking", R, setup=linking)
bpy.data.objects["Lamp"].light_linking.receiver_collection = None
emit(results)
'''

EXPECT = {
    "no_selection": "No object selected",
    "empty": "'Empty' is an empty object, not a mesh",
    "curve": "'Curve' is a curve object, not a mesh: convert it with Object › Convert › Mesh",
    "text": "'Text' is a text object",
    "no_faces": "Mesh 'Wire' has no faces",
    "linked": "'LibCube' is linked from library",
    "mixed": "'Empty' is an empty object",
    "restore_not_applied": "'Sphere': the Phong Study is not applied",
    "render_no_study": "No object in scene 'Scene' shows a Phong Study material",
    "render_unstudied_mesh": "Mesh 'Box' shows no Phong Study material",
    "render_no_camera": "Scene 'Scene' has no active camera",
    "verify_no_camera": "Scene 'Scene' has no active camera",
    "compare_no_camera": "Scene 'Scene' has no active camera",
    "area_light": "Unsupported light 'Panel' (area)",
    "spot_light": "Unsupported light 'Beam' (spot): the study lights with point and sun lights "
                  "only",
    "osl_eevee": "Material 'Red · Phong Study' uses the OSL backend, which EEVEE cannot run",
    "unwritable": "is not writable",
    "relative_unsaved": "is relative to the .blend file, which is not saved yet",
    "nan_exponent": "Material 'Red · Phong Study' has exponent nan",
    "aa_samples_not_square": "AA Samples: expected a square number (1, 4, 9, 16, ...)",
    "tolerance_zero": "The Verify tolerance 0 is not a number > 0",
    "collection_instance": "Mesh 'Trunk', instanced by 'Grove', shows no Phong Study material",
    "zero_scale": "Mesh 'Sphere' has a zero scale",
    "shadow_catcher": "'Sphere' is a shadow catcher: the study has no shadows to catch, so "
                      "turn it off (Object Properties › Visibility › Shadow Catcher)",
    "light_linking": "Light 'Lamp' lights only the collection 'OnlyThese' (Light Linking): "
                     "the study lights every object with every light, so clear its Light "
                     "Linking receiver collection",
}


def test_each_bad_input_is_refused_by_name_and_changes_nothing(tmp_path):
    result, _ = run(SCRIPT, tmp_path, args=[str(tmp_path)])
    assert set(result) == set(EXPECT)
    for name, expected in EXPECT.items():
        r = result[name]
        assert r["res"] is None, (name, r)
        assert r["err"].startswith("Error: "), (name, r)
        assert expected in r["err"], (name, r["err"])
        assert r["diff"] == [], (name, r["diff"])


def test_no_lights_is_a_warning_not_an_error(tmp_path):
    result, stdout = run(r'''
        standard_scene()
        for name in ("Lamp", "Sun"):
            bpy.data.objects.remove(bpy.data.objects[name])
        select("Sphere")
        res = call(bpy.ops.phong.apply_study)
        emit({"res": res, "applied": bpy.data.objects["Sphere"].phong_study.applied})
        call(bpy.ops.phong.restore)
    ''', tmp_path)
    assert result["res"] == [["FINISHED"], None]
    assert result["applied"]
    assert "Warning: Scene 'Scene' has no point or sun light" in stdout

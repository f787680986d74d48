"""The scenes the grader is tested on (tests/test_grading.py) and pictured with
(tools/grading_images.py): the three demos and ``backlit``. Imported by name: tests/ is on
sys.path."""

from blender_phong import demo, meshgen
from blender_phong.scene import Light, Material, MeshObject, Scene


def backlit_scene(resolution):
    """The three spheres of ``modes`` lit from behind with a low exponent: the unlit limbs the
    camera sees hold the highlight ``specular-unlit`` puts there (invisible in the demos)."""
    base = demo.build("modes", resolution)
    materials = [Material(name=m.name, ambient=m.ambient, diffuse=m.diffuse,
                          specular=m.specular, exponent=2.0, shading=m.shading)
                 for m in base.materials]
    light = Light(name="Back", type="POINT", matrix_world=demo.trs((1.0, 5.0, 1.0)))
    mesh = meshgen.uv_sphere(12, 6)
    objects = [MeshObject(name=ob.name, matrix_world=ob.matrix_world, positions=mesh.positions,
                          triangles=mesh.triangles, corner_normals=mesh.corner_normals,
                          materials=ob.materials) for ob in base.objects]
    return Scene(camera=base.camera, lights=[light], materials=materials, objects=objects)


def scenes(resolution):
    """name → a function building the scene at ``resolution`` (width, height)."""
    out = {name: (lambda name=name: demo.build(name, resolution)) for name in demo.NAMES}
    out["backlit"] = lambda: backlit_scene(resolution)
    return out

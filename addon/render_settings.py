"""Render settings for a study render: local illumination only, pixel-centre sampling, linear
32-bit float output. Only what the scene calls for is turned on, and every change is reported.

The study materials are emission-only (the formula is computed in the shader or the modifier),
so anything a renderer adds on top — bounces, denoising, filtering across pixels, tone mapping,
shadows, bloom — could only move a pixel away from the formula. The function switches those off
and says so; anti-aliasing (N samples) is the one option a scene may ask for.
"""

import bpy

from blender_phong import variants

from .builders.common import TERMS

#: Gaussian filter width (px) that makes one Cycles sample land on the pixel centre (measured to
#: within 4e-6 px). BOX would be forced to width 1.0 by Blender's sync.
CENTRE_FILTER_WIDTH = 0.01
#: Cycles' default Gaussian width, used when anti-aliasing with N samples.
AA_FILTER_WIDTH = 1.5

WORLD_NAME = "Phong Study World"


def eevee_engine_id():
    """EEVEE's engine id: 'BLENDER_EEVEE_NEXT' in 4.2–4.5, 'BLENDER_EEVEE' from 5.0."""
    return variants.blender_engine_id("eevee", bpy.app.version)


class _Recorder:
    """Sets attributes, remembering each old value (for restore) and why (for the report)."""

    def __init__(self):
        self.report = []
        self.undo = []

    def set(self, owner, attr, value, label, why):
        if not hasattr(owner, attr):
            return False
        old = getattr(owner, attr)
        if hasattr(old, "__len__") and not isinstance(old, str):
            old = tuple(old)
        self.undo.append((owner, attr, old))
        setattr(owner, attr, value)
        self.report.append((label, value, why))
        return True

    def note(self, label, value, why):
        self.report.append((label, value, why))

    def added(self, remove):
        """Something was created for the study: ``remove()`` takes it away on restore."""
        self.undo.append((None, remove, None))


def _black_world(scene, rec):
    """A world that adds nothing: black background, strength 0 (the user's world is untouched,
    only the scene's pointer changes)."""
    world = bpy.data.worlds.get(WORLD_NAME)
    if world is None:
        world = bpy.data.worlds.new(WORLD_NAME)
        name = world.name
        # Restored after the scene's own world is back (undo runs newest first).
        rec.added(lambda: _remove_if_unused(bpy.data.worlds, name))
    world.color = (0.0, 0.0, 0.0)
    tree = world.node_tree
    if tree is not None:
        # 5.x worlds always have a node tree with a grey Background: make it black.
        for node in tree.nodes:
            if node.bl_idname == "ShaderNodeBackground":
                node.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
                node.inputs["Strength"].default_value = 0.0
    rec.set(scene, "world", world, "scene.world", "black world: no light but the formula's; "
            "the background the evaluator expects is (0, 0, 0)")


def _color_management(scene, rec):
    why = "no tone mapping: EXR is linear anyway, and previews then show the formula's values"
    vs = scene.view_settings
    rec.set(vs, "view_transform", "Standard", "view_settings.view_transform", why)
    rec.set(vs, "look", "None", "view_settings.look", why)
    rec.set(vs, "exposure", 0.0, "view_settings.exposure", why)
    rec.set(vs, "gamma", 1.0, "view_settings.gamma", why)
    rec.set(vs, "use_curve_mapping", False, "view_settings.use_curve_mapping", why)
    rec.set(vs, "use_white_balance", False, "view_settings.use_white_balance", why)


def _output(scene, rec):
    im = scene.render.image_settings
    if hasattr(im, "media_type"):
        # 5.x picks the format family first; multilayer EXR is its own media type.
        rec.set(im, "media_type", "MULTI_LAYER_IMAGE", "image_settings.media_type",
                "multilayer EXR carries the AOVs beside Combined")
    rec.set(im, "file_format", "OPEN_EXR_MULTILAYER", "image_settings.file_format",
            "multilayer EXR carries the ambient/diffuse/specular AOVs beside Combined")
    rec.set(im, "color_depth", "32", "image_settings.color_depth",
            "32-bit float: half float would round values by up to 5e-4")
    rec.set(im, "exr_codec", "ZIP", "image_settings.exr_codec", "lossless compression")
    rec.set(im, "color_mode", "RGBA", "image_settings.color_mode", "keep alpha (coverage)")
    rec.set(scene.render, "use_compositing", False, "render.use_compositing",
            "a compositor tree could change Combined")
    rec.set(scene.render, "use_sequencer", False, "render.use_sequencer",
            "sequencer strips could replace the render")
    rec.set(scene.render, "film_transparent", False, "render.film_transparent",
            "the background renders as the black world")
    rec.set(scene.render, "use_motion_blur", False, "render.use_motion_blur",
            "the formula has no time: one instant")
    rec.set(scene.render, "dither_intensity", 0.0, "render.dither_intensity",
            "no noise added to the output")
    rec.set(im, "color_management", "FOLLOW_SCENE", "image_settings.color_management",
            "the scene's linear colour space: an override would convert the EXR's values")
    rec.set(scene.render, "use_freestyle", False, "render.use_freestyle",
            "Freestyle draws lines over the render, which the formula has not")
    rec.set(scene.render, "use_stamp", False, "render.use_stamp",
            "stamp burns text into the image (the metadata fields stay as they are)")
    rec.set(scene.render, "use_multiview", False, "render.use_multiview",
            "stereo renders two views; the study judges one camera's")
    rec.note("render.filepath", "render.exr in the output folder",
             "the study's own file (put back after the render)")


def _view_layers(scene, rec):
    """What a view layer can put in place of the study: its material or world override, its
    surfaces off, its denoiser (Cycles); on every layer, like the AOVs."""
    for layer in scene.view_layers:
        at = f"view_layers[{layer.name!r}]"
        if layer.material_override is not None:
            rec.set(layer, "material_override", None, f"{at}.material_override",
                    "the study materials are what renders")
        if getattr(layer, "world_override", None) is not None:
            rec.set(layer, "world_override", None, f"{at}.world_override",
                    "the study's black world")
        rec.set(layer, "use_solid", True, f"{at}.use_solid", "surfaces render")
        cycles = getattr(layer, "cycles", None)
        if cycles is not None:
            rec.set(cycles, "use_denoising", False, f"{at}.cycles.use_denoising",
                    "the denoiser smears a 1-sample image")


def _aovs(scene, rec):
    """Register the shader AOVs every study material writes, on every view layer."""
    for layer in scene.view_layers:
        rec.set(layer, "use_pass_combined", True, f"view_layers[{layer.name!r}].use_pass_combined",
                "Combined is the formula's sum")
        names = {a.name for a in layer.aovs}
        for term in TERMS:
            if term in names:
                continue
            aov = layer.aovs.add()
            aov.name = term
            aov.type = "COLOR"
            rec.added(lambda layer=layer, term=term: _remove_aov(layer, term))
            rec.note(f"view_layers[{layer.name!r}].aovs[{term!r}]", "COLOR",
                     f"the study shaders write the {term} term to this AOV")


def _camera_dof(scene, rec):
    cam = scene.camera
    if cam is not None and cam.type == "CAMERA" and cam.data.dof.use_dof:
        rec.set(cam.data.dof, "use_dof", False, f"camera '{cam.name}'.dof.use_dof",
                "a pinhole camera: every pixel sees one point, as the evaluator assumes")


def _cycles(scene, aa_samples, rec):
    cy = scene.cycles
    rec.set(scene.render, "engine", "CYCLES", "render.engine", "study engine: Cycles")
    rec.set(cy, "device", "CPU", "cycles.device", "CPU: reproducible float32 shading")
    uses_osl = any(m.phong_study.is_study and m.phong_study.backend == "OSL"
                   for m in bpy.data.materials if m.users)
    if uses_osl:
        rec.set(cy, "shading_system", True, "cycles.shading_system",
                "a study material uses the OSL backend: its Script node needs OSL (CPU only)")
    else:
        rec.set(cy, "shading_system", False, "cycles.shading_system",
                "no OSL material: SVM is Cycles' faster shading system")
    rec.set(cy, "samples", aa_samples, "cycles.samples",
            "1: one sample per pixel at its centre" if aa_samples == 1
            else f"{aa_samples} samples for anti-aliasing; the evaluator supersamples to match")
    rec.set(cy, "use_adaptive_sampling", False, "cycles.use_adaptive_sampling",
            "every pixel gets the same samples")
    rec.set(cy, "use_denoising", False, "cycles.use_denoising",
            "the denoiser smears a 1-sample image (0.75 came back as 0.37-2.07)")
    rec.set(cy, "pixel_filter_type", "GAUSSIAN", "cycles.pixel_filter_type",
            "Gaussian honours a tiny width (BOX is forced to 1.0)")
    width = CENTRE_FILTER_WIDTH if aa_samples == 1 else AA_FILTER_WIDTH
    rec.set(cy, "filter_width", width, "cycles.filter_width",
            "0.01 px: the sample lands on the pixel centre" if aa_samples == 1
            else "Cycles' default Gaussian for anti-aliasing")
    for attr in ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces",
                 "volume_bounces", "transparent_max_bounces"):
        rec.set(cy, attr, 0, f"cycles.{attr}",
                "local illumination only (the lecture's model has no bounces)")
    rec.set(cy, "caustics_reflective", False, "cycles.caustics_reflective", "no bounces")
    rec.set(cy, "caustics_refractive", False, "cycles.caustics_refractive", "no bounces")
    rec.set(cy, "sample_clamp_direct", 0.0, "cycles.sample_clamp_direct",
            "no clamping of bright values (specular may exceed 1)")
    rec.set(cy, "sample_clamp_indirect", 0.0, "cycles.sample_clamp_indirect", "no clamping")
    rec.set(cy, "seed", 0, "cycles.seed", "fixed seed: the same image every run")
    rec.set(cy, "use_animated_seed", False, "cycles.use_animated_seed", "fixed seed")
    rec.set(cy, "film_exposure", 1.0, "cycles.film_exposure", "no exposure scaling")
    rec.set(cy, "use_light_tree", False, "cycles.use_light_tree",
            "lights are read by the formula, not sampled")
    rec.set(cy, "use_guiding", False, "cycles.use_guiding", "no path guiding: no paths")
    rec.set(cy, "use_layer_samples", "IGNORE", "cycles.use_layer_samples",
            "a view layer's own samples would override the study's")
    rec.set(cy, "use_pixel_jitter", False, "cycles.use_pixel_jitter",
            "no jitter: the sample stays at the pixel centre")
    rec.set(cy, "use_sample_subset", False, "cycles.use_sample_subset",
            "a subset would render other samples than asked for")
    rec.set(cy, "sample_offset", 0, "cycles.sample_offset", "samples from the first")
    rec.set(cy, "time_limit", 0.0, "cycles.time_limit",
            "a time limit could stop before the samples asked for")
    for attr in ("ao_bounces", "ao_bounces_render", "min_light_bounces",
                 "min_transparent_bounces"):
        rec.set(cy, attr, 0, f"cycles.{attr}", "local illumination only")
    rec.set(cy, "use_fast_gi", False, "cycles.use_fast_gi", "no global illumination")
    rec.set(cy, "use_camera_cull", False, "cycles.use_camera_cull",
            "no culling: the render holds every object the export does")
    rec.set(cy, "use_distance_cull", False, "cycles.use_distance_cull", "no culling")
    rec.set(cy, "feature_set", "SUPPORTED", "cycles.feature_set",
            "experimental adaptive subdivision would dice meshes at render time, past the "
            "exported triangles")


def _eevee(scene, aa_samples, rec):
    ee = scene.eevee
    rec.set(scene.render, "engine", eevee_engine_id(), "render.engine",
            f"study engine: EEVEE ({eevee_engine_id()} in Blender "
            f"{bpy.app.version_string})")
    rec.set(ee, "taa_render_samples", aa_samples, "eevee.taa_render_samples",
            "1: one sample at the pixel centre" if aa_samples == 1
            else f"{aa_samples} samples for anti-aliasing")
    rec.set(scene.render, "filter_size", 0.0 if aa_samples == 1 else AA_FILTER_WIDTH,
            "render.filter_size", "0: no filtering across pixels" if aa_samples == 1
            else "default filter for anti-aliasing")
    rec.set(ee, "use_shadows", False, "eevee.use_shadows",
            "the formula has no shadows (and the material is emission only)")
    rec.set(ee, "use_raytracing", False, "eevee.use_raytracing", "local illumination only")
    rec.set(ee, "use_gtao", False, "eevee.use_gtao", "no ambient occlusion")
    rec.set(ee, "use_fast_gi", False, "eevee.use_fast_gi", "no global illumination")
    rec.set(ee, "use_bloom", False, "eevee.use_bloom", "no bloom")
    rec.set(ee, "use_volumetric_shadows", False, "eevee.use_volumetric_shadows", "no volumes")
    rec.set(ee, "clamp_surface_direct", 0.0, "eevee.clamp_surface_direct", "no clamping")
    rec.set(ee, "clamp_surface_indirect", 0.0, "eevee.clamp_surface_indirect", "no clamping")
    rec.set(scene.render, "use_high_quality_normals", True, "render.use_high_quality_normals",
            "10-bit normals would move n·L by ~1e-3, over half the 2e-3 tolerance")
    rec.set(ee, "time_limit", 0.0, "eevee.time_limit",
            "a time limit could stop before the samples asked for")


def configure_study_render(scene, engine="CYCLES", aa_samples=1, undo=None):
    """Configure ``scene`` for a study render.

    engine : 'CYCLES' or 'EEVEE'; aa_samples : int ≥ 1 (1 = one sample at each pixel centre).
    undo : optional list; receives (owner, attribute, old value) per change, for
           :func:`restore_settings`.
    Returns a list of (setting, value, why) — what was set and why.
    """
    engine = engine.upper()
    if engine.lower() not in variants.ENGINE_NAMES:
        names = " or ".join(repr(e.upper()) for e in variants.ENGINE_NAMES)
        raise ValueError(f"engine: expected {names}, got {engine!r}")
    if int(aa_samples) < 1:
        raise ValueError(f"aa_samples: expected an integer >= 1, got {aa_samples!r}")
    aa_samples = int(aa_samples)
    rec = _Recorder()
    if engine == "CYCLES":
        _cycles(scene, aa_samples, rec)
    else:
        _eevee(scene, aa_samples, rec)
    _black_world(scene, rec)
    _color_management(scene, rec)
    _output(scene, rec)
    _camera_dof(scene, rec)
    _view_layers(scene, rec)
    _aovs(scene, rec)
    _layer_choice(scene, rec)
    if undo is not None:
        undo.extend(rec.undo)
    return rec.report


def _layer_choice(scene, rec):
    from .visibility import render_layer

    used = [layer.name for layer in scene.view_layers if layer.use]
    layer = render_layer(scene)
    if scene.render.use_single_layer:
        why = "Render Single Layer: the active view layer, as F12 renders it"
    elif len(used) > 1:
        why = (f"{len(used)} view layers render ({', '.join(map(repr, used))}); a picture of "
               "several is the compositor's, which the study turns off, so it renders the "
               "active one")
    else:
        why = "the one view layer that renders"
    rec.note("view_layer", layer.name, why)
    for other in scene.view_layers:
        if other.use != (other == layer):
            rec.set(other, "use", other == layer, f"view_layers[{other.name!r}].use",
                    f"the study renders view layer {layer.name!r} alone ({why})")


def border_pixels(render):
    """(x0, y0, x1, y1): the pixels a render border renders, x from the left and y from the
    bottom of the image, or None without a border. As Blender computes them
    (``render_init_from_main``): the float32 product of each border fraction and the image
    side, truncated to an integer. (The catalogue's border renders check it against Blender's
    own output: verify fails on a border off by one pixel.)"""
    import numpy as np

    if not render.use_border:
        return None
    w = np.float32(render.resolution_x * render.resolution_percentage // 100)
    h = np.float32(render.resolution_y * render.resolution_percentage // 100)
    f = np.float32
    return (int(f(render.border_min_x) * w), int(f(render.border_min_y) * h),
            int(f(render.border_max_x) * w), int(f(render.border_max_y) * h))


def refusals(scene, engine):
    """The render settings a study can neither follow nor neutralise, each named with what to
    do (``preflight`` adds them to its refusals)."""
    found = []
    border = border_pixels(scene.render)
    if border is not None and (border[2] <= border[0] or border[3] <= border[1]):
        found.append(f"The render border of scene '{scene.name}' covers "
                     f"{max(border[2] - border[0], 0)}x{max(border[3] - border[1], 0)} pixels, "
                     "so Blender would render nothing: draw a larger one (Ctrl+B in the "
                     "camera view) or turn it off (Output Properties › Format › Render Region)")
    return found


def restore_settings(undo):
    """Put back what :func:`configure_study_render` changed (newest first) and remove what it
    added (the black world, the AOVs on the view layers), so the user's scene is as it was."""
    for owner, attr, old in reversed(undo):
        try:
            if owner is None:
                attr()
            else:
                setattr(owner, attr, old)
        except (AttributeError, TypeError, ValueError, ReferenceError, RuntimeError):
            pass


def _remove_if_unused(collection, name):
    block = collection.get(name)
    if block is not None and block.users == 0:
        collection.remove(block)


def _remove_aov(layer, name):
    aov = next((a for a in layer.aovs if a.name == name), None)
    if aov is not None:
        layer.aovs.remove(aov)


"""Every render setting Blender exposes, and what a study render does with it (docs/scenes.md).

Each RNA property of ``scene.render``, ``scene.cycles``, ``scene.eevee``, the view layer (and its
Cycles settings), ``scene.view_settings``, ``scene.display_settings``, the output's
``image_settings`` and ``scene`` itself has one decision here:

- ``FOLLOW``: the study renders and judges what the setting makes Blender render (the export
  reads the render depsgraph, the camera, the frame, the border);
- ``NEUTRALISE``: :func:`render_settings.configure_study_render` sets it for the study render
  and records it with its reason in render.json (the UI puts the user's value back);
- ``REFUSE``: the study cannot follow or neutralise it: preflight refuses it by name;
- ``NONE``: it does not change the study render's pixels (metadata, viewport, baking, movie
  output, settings that act only through another setting the study neutralises).

Keys are ``owner.property`` (owner one of :data:`OWNERS`); a key may end in ``*`` for a group.
``tests/blender/test_render_decisions.py`` enumerates the properties from Blender's RNA in both
wheels and fails on one without a decision, and checks that every ``NEUTRALISE`` is set.
"""

FOLLOW, NEUTRALISE, REFUSE, NONE = "follow", "neutralise", "refuse", "none"

#: The owners whose RNA properties are enumerated, as read from a scene.
OWNERS = ("render", "cycles", "eevee", "view_layer", "view_layer.cycles", "view_settings",
          "display_settings", "image_settings", "scene")

_VIEWPORT = "viewport or preview only"
_META = "metadata written beside the pixels, not the pixels"
_OUTPUT = "how and where the file is written, not its values"
_BAKE = "baking only, not a render"
_MOVIE = "movie output only; the study writes an EXR"
_LINEAR = "EXR values are linear whatever the display (measured: AgX, Standard, Filmic equal)"
_PASSES = "an extra pass beside Combined; Combined and the study's AOVs are unchanged"
_NO_BOUNCE = "acts on bounced, sampled or filtered light; the study's emission-only render " \
             "with 0 bounces has none"
_VOLUMES = "volumes are refused by name (preflight), so this has nothing to act on"
_HAIR = "hair and grease pencil are refused by name (preflight)"
_DOF_OFF = "acts through depth of field, which the study turns off"
_MB_OFF = "acts through motion blur, which the study turns off"
_MV_OFF = "acts through stereo / multiview, which the study turns off"
_FS_OFF = "acts through Freestyle, which the study turns off"
_DN_OFF = "acts through the denoiser, which the study turns off"
_AD_OFF = "acts through adaptive sampling, which the study turns off"
_CO_OFF = "acts through the compositor or sequencer, which the study turns off"
_SIMPLIFY = "followed: the render depsgraph the export reads is evaluated with it"
_ID = "data-block bookkeeping"
_READ = "read-only"

DECISIONS = {
    # --- scene.render -------------------------------------------------------------------------
    "render.engine": (NEUTRALISE, "the study's engine (Cycles or EEVEE)"),
    "render.has_multiple_engines": (NONE, _READ),
    "render.resolution_x": (FOLLOW, "the camera's image size (scene.json camera)"),
    "render.resolution_y": (FOLLOW, "the camera's image size"),
    "render.resolution_percentage": (FOLLOW, "the image size, truncated as Blender does"),
    "render.pixel_aspect_x": (FOLLOW, "the view plane (scene.json camera)"),
    "render.pixel_aspect_y": (FOLLOW, "the view plane"),
    "render.use_border": (FOLLOW, "the evaluator judges exactly the border's pixels "
                                  "(camera.border)"),
    "render.use_crop_to_border": (FOLLOW, "the image is the border's size (camera.crop_to_border)"),
    "render.border_*": (FOLLOW, "the border's pixels, as Blender truncates them"),
    "render.use_single_layer": (FOLLOW, "which view layer renders (visibility.render_layer)"),
    "render.film_transparent": (NEUTRALISE, "the background is the black world"),
    "render.filter_size": (NEUTRALISE, "EEVEE's pixel filter (Cycles: cycles.filter_width)"),
    "render.dither_intensity": (NEUTRALISE, "no noise added"),
    "render.use_motion_blur": (NEUTRALISE, "the formula has no time"),
    "render.motion_blur_*": (NONE, _MB_OFF),
    "render.use_compositing": (NEUTRALISE, "a compositor tree could change Combined"),
    "render.use_sequencer": (NEUTRALISE, "sequencer strips could replace the render"),
    "render.use_sequencer_override_scene_strip": (NONE, _CO_OFF),
    "render.compositor_*": (NONE, _CO_OFF),
    "render.use_compositor_frames_cache": (NONE, _CO_OFF),
    "render.sequencer_gl_preview": (NONE, _CO_OFF),
    "render.use_freestyle": (NEUTRALISE, "Freestyle draws lines over the render"),
    "render.line_thickness*": (NONE, _FS_OFF),
    "render.use_stamp": (NEUTRALISE, "stamp burns text into the image"),
    "render.use_stamp_*": (NONE, "what the stamp says: burnt in only with use_stamp (off), "
                                 "else metadata"),
    "render.stamp_*": (NONE, "how the stamp looks: burnt in only with use_stamp (off)"),
    "render.metadata_input": (NONE, _META),
    "render.use_multiview": (NEUTRALISE, "stereo renders two views; the study judges one"),
    "render.views*": (NONE, _MV_OFF),
    "render.stereo_views": (NONE, _MV_OFF),
    "render.use_spherical_stereo": (NONE, _MV_OFF),
    "render.use_high_quality_normals": (NEUTRALISE, "EEVEE: 10-bit normals would move n·L"),
    "render.use_simplify": (FOLLOW, _SIMPLIFY),
    "render.simplify_subdivision": (NONE, _VIEWPORT),
    "render.simplify_subdivision_render": (FOLLOW, _SIMPLIFY),
    "render.simplify_child_particles": (NONE, _VIEWPORT),
    "render.simplify_child_particles_render": (FOLLOW, _SIMPLIFY),
    "render.simplify_volumes": (NONE, _VOLUMES),
    "render.simplify_gpencil*": (NONE, _HAIR),
    "render.use_simplify_normals": (NONE, _VIEWPORT),
    "render.hair_type": (NONE, _HAIR),
    "render.hair_subdiv": (NONE, _HAIR),
    "render.fps": (NONE, "the study renders one frame, the current one"),
    "render.fps_base": (NONE, "the study renders one frame, the current one"),
    "render.frame_map_*": (FOLLOW, "time remapping: the render and the export evaluate the "
                                   "same frame"),
    "render.image_settings": (NONE, "its own settings are listed under image_settings"),
    "render.filepath": (NEUTRALISE, "the study's own render.exr (set and put back around "
                                    "the render)"),
    "render.file_extension": (NONE, _READ),
    "render.is_movie_format": (NONE, _READ),
    "render.use_file_extension": (NONE, _OUTPUT),
    "render.use_overwrite": (NONE, _OUTPUT + " (a study writes into a new folder)"),
    "render.use_placeholder": (NONE, _OUTPUT),
    "render.save_output": (NONE, _OUTPUT),
    "render.ffmpeg": (NONE, _MOVIE),
    "render.bake*": (NONE, _BAKE),
    "render.use_bake_*": (NONE, _BAKE),
    "render.preview_pixel_size": (NONE, _VIEWPORT),
    "render.ppm_*": (NONE, _META),
    "render.threads*": (NONE, "how many CPU threads, not what they compute"),
    "render.use_lock_interface": (NONE, "the UI during a render"),
    "render.use_persistent_data": (NONE, "caches data between renders; same pixels"),
    "render.use_render_cache": (NONE, "caches data between renders; same pixels"),
    "render.use_texture_cache": (NONE, "the study's materials read no image texture"),
    "render.use_auto_generate_texture_cache": (NONE, "the study's materials read no image "
                                                     "texture"),
    "render.anisotropic_filter": (NONE, "the study's materials read no image texture"),
    # --- scene.cycles -------------------------------------------------------------------------
    "cycles.device": (NEUTRALISE, "CPU: reproducible float32, and where OSL runs"),
    "cycles.shading_system": (NEUTRALISE, "OSL only where a study material uses it"),
    "cycles.samples": (NEUTRALISE, "1 (or the study's AA samples)"),
    "cycles.use_layer_samples": (NEUTRALISE, "the view layer's own samples would override the "
                                             "study's"),
    "cycles.use_adaptive_sampling": (NEUTRALISE, "every pixel gets the same samples"),
    "cycles.adaptive_*": (NONE, _AD_OFF),
    "cycles.use_denoising": (NEUTRALISE, "the denoiser smears a 1-sample image"),
    "cycles.denois*": (NONE, _DN_OFF),
    "cycles.pixel_filter_type": (NEUTRALISE, "Gaussian honours a tiny width"),
    "cycles.filter_width": (NEUTRALISE, "0.01 px: the sample lands on the pixel centre"),
    "cycles.use_pixel_jitter": (NEUTRALISE, "no jitter: the sample stays at the pixel centre"),
    "cycles.sampling_pattern": (NONE, "with a 0.01 px filter every pattern samples the centre; "
                                      "with AA samples the verdict's filter envelope holds "
                                      "every position"),
    "cycles.*scrambling_distance": (NONE, "sample correlation across pixels; as "
                                          "sampling_pattern"),
    "cycles.use_sample_subset": (NEUTRALISE, "a subset would render other samples than asked"),
    "cycles.sample_offset": (NEUTRALISE, "the first sample from the start"),
    "cycles.sample_subset_length": (NONE, "acts through use_sample_subset, which is off"),
    "cycles.time_limit": (NEUTRALISE, "a time limit could stop before the samples asked for"),
    "cycles.*_bounces": (NEUTRALISE, "local illumination only"),
    "cycles.ao_bounces*": (NEUTRALISE, "local illumination only"),
    "cycles.caustics_*": (NEUTRALISE, "no bounces"),
    "cycles.sample_clamp_*": (NEUTRALISE, "no clamping (specular may exceed 1)"),
    "cycles.seed": (NEUTRALISE, "the same image every run"),
    "cycles.use_animated_seed": (NEUTRALISE, "the same image every run"),
    "cycles.film_exposure": (NEUTRALISE, "no exposure scaling"),
    "cycles.use_light_tree": (NEUTRALISE, "lights are read by the formula, not sampled"),
    "cycles.use_guiding": (NEUTRALISE, "no path guiding: no paths"),
    "cycles.use_fast_gi": (NEUTRALISE, "no global illumination"),
    "cycles.use_camera_cull": (NEUTRALISE, "no culling: the render holds what the export does"),
    "cycles.use_distance_cull": (NEUTRALISE, "no culling"),
    "cycles.feature_set": (NEUTRALISE, "Supported: experimental adaptive subdivision would "
                                       "dice meshes at render time, past the exported ones"),
    "cycles.camera_cull_margin": (NONE, "acts through camera culling, which is off"),
    "cycles.distance_cull_margin": (NONE, "acts through distance culling, which is off"),
    "cycles.*guiding*": (NONE, "acts through path guiding, which is off"),
    "cycles.fast_gi_method": (NONE, "acts through fast GI, which is off"),
    "cycles.blur_glossy": (NONE, _NO_BOUNCE),
    "cycles.light_sampling_threshold": (NONE, _NO_BOUNCE),
    "cycles.direct_light_sampling_type": (NONE, _NO_BOUNCE),
    "cycles.min_light_bounces": (NEUTRALISE, "local illumination only"),
    "cycles.min_transparent_bounces": (NEUTRALISE, "local illumination only"),
    "cycles.film_transparent_*": (NONE, "acts through film transparency, which is off"),
    "cycles.rolling_shutter_*": (NONE, _MB_OFF),
    "cycles.volume_*": (NONE, _VOLUMES),
    "cycles.dicing_*": (NONE, "adaptive subdivision only (feature_set: Supported)"),
    "cycles.offscreen_dicing_scale": (NONE, "adaptive subdivision only"),
    "cycles.max_subdivisions": (NONE, "adaptive subdivision only"),
    "cycles.texture_*": (NONE, "the study's materials read no image texture"),
    "cycles.debug_*": (NONE, "acceleration structures and CPU kernels: the same hits"),
    "cycles.tile_size": (NONE, "how the image is split for rendering"),
    "cycles.use_auto_tile": (NONE, "how the image is split for rendering"),
    "cycles.preview_*": (NONE, _VIEWPORT),
    "cycles.use_preview_*": (NONE, _VIEWPORT),
    "cycles.bake_type": (NONE, _BAKE),
    "cycles.name": (NONE, _ID),
    # --- scene.eevee --------------------------------------------------------------------------
    "eevee.taa_render_samples": (NEUTRALISE, "1 sample at the pixel centre (or the AA "
                                             "samples)"),
    "eevee.taa_samples": (NONE, _VIEWPORT),
    "eevee.use_taa_reprojection": (NONE, _VIEWPORT),
    "eevee.use_shadow_jitter_viewport": (NONE, _VIEWPORT),
    "eevee.use_shadows": (NEUTRALISE, "the formula has no shadows"),
    "eevee.shadow_*": (NONE, "acts through shadows, which are off"),
    "eevee.use_raytracing": (NEUTRALISE, "local illumination only"),
    "eevee.ray_tracing_*": (NONE, "acts through ray tracing, which is off"),
    "eevee.use_gtao": (NEUTRALISE, "no ambient occlusion"),
    "eevee.gtao_*": (NONE, "acts through ambient occlusion, which is off"),
    "eevee.use_fast_gi": (NEUTRALISE, "no global illumination"),
    "eevee.fast_gi_*": (NONE, "acts through fast GI, which is off"),
    "eevee.use_bloom": (NEUTRALISE, "no bloom"),
    "eevee.use_volumetric_shadows": (NEUTRALISE, "no volumes"),
    "eevee.clamp_surface_*": (NEUTRALISE, "no clamping"),
    "eevee.clamp_volume_*": (NONE, _VOLUMES),
    "eevee.volumetric_*": (NONE, _VOLUMES),
    "eevee.use_volume_custom_range": (NONE, _VOLUMES),
    "eevee.gi_*": (NONE, _NO_BOUNCE),
    "eevee.direct_light_intensity": (NONE, "scales light on BSDFs; the study's materials are "
                                           "emission only"),
    "eevee.indirect_light_intensity": (NONE, _NO_BOUNCE),
    "eevee.light_threshold": (NONE, "light influence on BSDFs; emission only"),
    "eevee.bokeh_*": (NONE, _DOF_OFF),
    "eevee.use_bokeh_jittered": (NONE, _DOF_OFF),
    "eevee.motion_blur_*": (NONE, _MB_OFF),
    "eevee.use_overscan": (NONE, "extra pixels for screen-space effects, which are off"),
    "eevee.overscan_size": (NONE, "extra pixels for screen-space effects, which are off"),
    "eevee.time_limit": (NEUTRALISE, "a time limit could stop before the samples asked for"),
    # --- the view layer -------------------------------------------------------------------------
    "view_layer.use": (NEUTRALISE, "the view layer that renders (visibility.render_layer) "
                                   "renders alone"),
    "view_layer.layer_collection": (FOLLOW, "exclusions, holdout, indirect only: the render "
                                            "depsgraph and the objects' own answers"),
    "view_layer.samples": (NONE, "ignored: cycles.use_layer_samples is set to Ignore"),
    "view_layer.material_override": (NEUTRALISE, "the study materials are what renders"),
    "view_layer.world_override": (NEUTRALISE, "the study's black world"),
    "view_layer.use_solid": (NEUTRALISE, "surfaces render"),
    "view_layer.use_sky": (NONE, "the world is the study's black one either way"),
    "view_layer.use_volumes": (NONE, _VOLUMES),
    "view_layer.use_strand": (NONE, _HAIR),
    "view_layer.use_grease_pencil": (NONE, _HAIR),
    "view_layer.use_ao": (NONE, "EEVEE Legacy's ambient occlusion"),
    "view_layer.use_motion_blur": (NONE, _MB_OFF),
    "view_layer.use_freestyle": (NONE, _FS_OFF),
    "view_layer.freestyle_settings": (NONE, _FS_OFF),
    "view_layer.use_pass_combined": (NEUTRALISE, "Combined is the formula's sum"),
    "view_layer.use_pass_*": (NONE, _PASSES),
    "view_layer.pass_*": (NONE, _PASSES),
    "view_layer.aovs": (NEUTRALISE, "the study adds its ambient, diffuse, specular AOVs"),
    "view_layer.lightgroups": (NONE, _PASSES),
    "view_layer.active_*": (NONE, "UI state"),
    "view_layer.name": (NONE, _ID),
    "view_layer.objects": (NONE, _READ),
    "view_layer.depsgraph": (NONE, _READ),
    "view_layer.has_export_collections": (NONE, _READ),
    "view_layer.cycles": (NONE, "its own settings are listed under view_layer.cycles"),
    "view_layer.eevee": (NONE, "EEVEE Legacy's layer settings"),
    "view_layer.cycles.use_denoising": (NEUTRALISE, "the denoiser smears a 1-sample image"),
    "view_layer.cycles.denoising_*": (NONE, _DN_OFF),
    "view_layer.cycles.use_pass_*": (NONE, _PASSES),
    "view_layer.cycles.pass_*": (NONE, _PASSES),
    "view_layer.cycles.name": (NONE, _ID),
    # --- colour management and the output file -------------------------------------------------
    "view_settings.view_transform": (NEUTRALISE, "Standard: " + _LINEAR + "; previews show "
                                                 "the formula's values"),
    "view_settings.look": (NEUTRALISE, "no look"),
    "view_settings.exposure": (NEUTRALISE, "no exposure"),
    "view_settings.gamma": (NEUTRALISE, "no gamma"),
    "view_settings.use_curve_mapping": (NEUTRALISE, "no curves"),
    "view_settings.use_white_balance": (NEUTRALISE, "no white balance"),
    "view_settings.curve_mapping": (NONE, "acts through use_curve_mapping, which is off"),
    "view_settings.white_balance_*": (NONE, "acts through use_white_balance, which is off"),
    "view_settings.use_hdr_view": (NONE, "the display only"),
    "view_settings.is_hdr": (NONE, _READ),
    "view_settings.support_emulation": (NONE, "the display only"),
    "display_settings.*": (NONE, "the display: " + _LINEAR),
    "image_settings.media_type": (NEUTRALISE, "multilayer EXR"),
    "image_settings.file_format": (NEUTRALISE, "multilayer EXR carries the AOVs"),
    "image_settings.color_depth": (NEUTRALISE, "32-bit float"),
    "image_settings.exr_codec": (NEUTRALISE, "lossless"),
    "image_settings.color_mode": (NEUTRALISE, "RGBA"),
    "image_settings.color_management": (NEUTRALISE, "the scene's (linear) colour space, not an "
                                                    "override"),
    "image_settings.linear_colorspace_settings": (NONE, "acts through color_management "
                                                        "Override, which is off"),
    "image_settings.view_settings": (NONE, "acts through color_management Override"),
    "image_settings.display_settings": (NONE, "acts through color_management Override"),
    "image_settings.has_linear_colorspace": (NONE, _READ),
    "image_settings.views_format": (NONE, _MV_OFF),
    "image_settings.stereo_3d_format": (NONE, _MV_OFF),
    "image_settings.use_preview": (NONE, "a JPEG preview beside the file"),
    "image_settings.use_exr_interleave": (NONE, _OUTPUT),
    "image_settings.compression": (NONE, "PNG's lossless compression; the study writes EXR"),
    "image_settings.quality": (NONE, "JPEG's; the study writes EXR"),
    "image_settings.*cineon*": (NONE, "Cineon / DPX only"),
    "image_settings.jpeg2k_*": (NONE, "JPEG 2000 only"),
    "image_settings.use_jpeg2k_*": (NONE, "JPEG 2000 only"),
    "image_settings.tiff_codec": (NONE, "TIFF only"),
    # --- scene ---------------------------------------------------------------------------------
    "scene.camera": (FOLLOW, "the camera that renders (markers bound to cameras included: the "
                             "current frame's)"),
    "scene.world": (NEUTRALISE, "a black world: the background the evaluator expects"),
    "scene.frame_*": (FOLLOW, "the current frame: the render and the export evaluate it"),
    "scene.timeline_markers": (FOLLOW, "camera markers: scene.camera at the current frame"),
    "scene.view_layers": (FOLLOW, "the one that renders (visibility.render_layer)"),
    "scene.background_set": (FOLLOW, "a background scene's objects are in the render "
                                     "depsgraph, so the export holds them"),
    "scene.objects": (FOLLOW, "what the render depsgraph draws (visibility.shown)"),
    "scene.collection": (FOLLOW, "what the render depsgraph draws (visibility.shown)"),
    "scene.rigidbody_world": (FOLLOW, "simulations at the current frame, in the depsgraph"),
    "scene.use_gravity": (FOLLOW, "simulations at the current frame"),
    "scene.gravity": (FOLLOW, "simulations at the current frame"),
    "scene.use_custom_simulation_range": (FOLLOW, "simulations at the current frame"),
    "scene.simulation_frame_*": (FOLLOW, "simulations at the current frame"),
    "scene.use_nodes": (NONE, _CO_OFF),
    "scene.node_tree": (NONE, _CO_OFF),
    "scene.compositing_node_group": (NONE, _CO_OFF),
    "scene.compositor_effects": (NONE, _CO_OFF),
    "scene.sequence_editor": (NONE, _CO_OFF),
    "scene.sequencer_colorspace_settings": (NONE, _CO_OFF),
    "scene.use_stamp_note": (NONE, "acts through use_stamp, which is off"),
    "scene.render": (NONE, "its own settings are listed under render"),
    "scene.cycles": (NONE, "its own settings are listed under cycles"),
    "scene.eevee": (NONE, "its own settings are listed under eevee"),
    "scene.view_settings": (NONE, "its own settings are listed under view_settings"),
    "scene.display_settings": (NONE, "its own settings are listed under display_settings"),
    "scene.display": (NONE, "Workbench and viewport shading"),
    "scene.hydra": (NONE, "the Hydra engine's settings"),
    "scene.cycles_curves": (NONE, _HAIR),
    "scene.grease_pencil*": (NONE, _HAIR),
    "scene.annotation": (NONE, _VIEWPORT),
    "scene.safe_areas": (NONE, _VIEWPORT),
    "scene.cursor": (NONE, _VIEWPORT),
    "scene.tool_settings": (NONE, _VIEWPORT),
    "scene.transform_orientation_slots": (NONE, _VIEWPORT),
    "scene.unit_settings": (NONE, "how lengths are shown"),
    "scene.keying_sets*": (NONE, "animation editing"),
    "scene.show_*": (NONE, _VIEWPORT),
    "scene.use_preview_range": (NONE, _VIEWPORT),
    "scene.lock_frame_selection_to_range": (NONE, _VIEWPORT),
    "scene.playback_loop_mode": (NONE, _VIEWPORT),
    "scene.sync_mode": (NONE, _VIEWPORT),
    "scene.time_jump_*": (NONE, _VIEWPORT),
    "scene.wrap_timeline_navigation": (NONE, _VIEWPORT),
    "scene.allow_preroll": (NONE, _MOVIE),
    "scene.active_clip": (NONE, "motion tracking"),
    "scene.audio_*": (NONE, "sound"),
    "scene.use_audio*": (NONE, "sound"),
    "scene.phong_study": (FOLLOW, "the study's own settings (engine, AA samples, output "
                                  "folder, tolerance): what the study renders with"),
    "scene.animation_data": (FOLLOW, "animation at the current frame, in the depsgraph"),
}
for _name in ("asset_data", "deep_hash", "id_type", "is_editable", "is_embedded_data",
              "is_evaluated", "is_library_indirect", "is_linked_packed", "is_missing",
              "is_nla_tweakmode", "is_runtime_data", "library", "library_weak_reference", "name",
              "name_full", "original", "override_library", "preview", "session_uid", "tag",
              "use_extra_user", "use_fake_user", "users"):
    DECISIONS[f"scene.{_name}"] = (NONE, _ID)


def decision(owner, prop):
    """The (kind, why) of ``owner.prop``: its own entry, else the most specific group (the
    longest key ending in ``*`` that matches), else None."""
    import fnmatch

    key = f"{owner}.{prop}"
    if key in DECISIONS:
        return DECISIONS[key]
    groups = [k for k in DECISIONS if "*" in k and k.startswith(owner + ".")
              and k.count(".") == key.count(".") and fnmatch.fnmatchcase(key, k)]
    if not groups:
        return None
    return DECISIONS[max(groups, key=len)]

"""Operators: apply / restore the study, switch modes, render, compare the three modes, verify.

Each operator's docstring is its tooltip. Bad input is reported with ``self.report({'ERROR'},
...)`` naming the object and what to do, and returns ``{'CANCELLED'}`` before anything changes.
Heavy imports (numpy, subprocess, the render module) happen inside ``execute``.
"""

import contextlib

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy.types import Operator

from blender_phong import variants

from . import properties

#: Folders inside the output folder, one per kind of result, so runs never overwrite each other.
RENDER_SUBDIR = "render"
VERIFY_SUBDIR = "verify"
COMPARISON_SUBDIR = "comparison"
COMPARISON_IMAGE = "comparison.png"

#: The tooltip opening of each mode button: "Flat · per triangle: evaluate ...".
_MODE_DESCRIPTIONS = {c.ident: f"{c.label}: {c.description}" for c in variants.MODES}


def _report_all(op, messages):
    for level, text in messages:
        op.report({level}, text)


def _refused(op, checked):
    """Report ``checked``'s refusals (a ``preflight.Preflight``), one report each: one thought
    per line in Blender's report popup and Info editor, rather than several joined in one.
    Returns whether anything was refused."""
    from .preflight import SHOWN_REFUSALS
    if not checked.refusals:
        return False
    for refusal in checked.refusals[:SHOWN_REFUSALS]:
        op.report({"ERROR"}, refusal)
    more = len(checked.refusals) - SHOWN_REFUSALS
    if more > 0:
        op.report({"ERROR"}, f"{more} more refusal(s): fix these first, then try again")
    return True


def _modes_label(materials):
    modes = sorted({m.phong_study.shading_mode for m in materials})
    if len(modes) == 1:
        return variants.label(variants.MODES, modes[0])
    return "mixed (" + ", ".join(variants.label(variants.MODES, m) for m in modes) + ")"


def _prepare_render(op, context, verify=False):
    """The render operators' preflight (``verify``: the render is then verified). Returns
    (output folder, render_study, materials) or None after reporting the refusal; warnings are
    reported and do not stop the render. Nothing is written yet: the output folder is checked,
    not made.

    Instances the render shows are followed: the checks run on the scene as the render will
    see it, each instance an object of its own (``instances.made_real``, put back before this
    returns), as ``blender-phong render`` checks its copy of the file after making them real."""
    from . import instances, preflight
    from .render import render_study
    scene = context.scene
    engine = scene.phong_study.engine
    # what the render shows, asked once (a probe render: docs/scenes.md)
    seen = preflight.shown(scene, engine)
    op._instances = instances.has_instances(seen)
    try:
        with (instances.made_real(scene, engine) if op._instances
              else contextlib.nullcontext()):
            if op._instances:
                seen = preflight.shown(scene, engine)
            objects = preflight.study_objects(scene, seen)
            checked = preflight.preflight(scene, objects, engine, verify=verify, seen=seen)
            materials = preflight.study_materials(objects)
        if _refused(op, checked):
            return None
        warnings = checked.check()
        base = preflight.output_folder(scene)
    except (preflight.StudyError, instances.InstanceError) as exc:
        op.report({"ERROR"}, str(exc))
        return None
    _report_all(op, [("WARNING", w) for w in warnings])
    return base, render_study, materials


def _timed_render(op, render_study, scene, out_dir, warm=0):
    """Run one study render into ``out_dir`` (a folder in the staging folder); returns
    (seconds, path of render.exr), or with ``warm`` renders more (see ``render.render_study``)
    (seconds of those, path). Where the render shows instances (``_prepare_render``), each is
    an object of its own for the render (``instances.made_real``) and the scene is put back."""
    import os
    import time

    from . import instances
    settings = scene.phong_study
    t0 = time.perf_counter()
    with (instances.made_real(scene, settings.engine) if getattr(op, "_instances", False)
          else contextlib.nullcontext()):
        # restore=True: the user's own render settings come back after the study render.
        result = render_study(scene, out_dir, settings.engine, settings.aa_samples,
                              restore=True, warm=warm)
    seconds = time.perf_counter() - t0
    return (result["warm_seconds"] if warm else seconds), os.fspath(result["render"])


def _triangles(scene):
    """Triangles the render's study meshes draw (their evaluated meshes, once per instance)."""
    import bpy

    from . import preflight
    depsgraph = bpy.context.evaluated_depsgraph_get()
    counts = {}
    total = 0
    for d in preflight.shown(scene).meshes:
        ob = d.object
        if d.holdout or not any(s.material is not None and s.material.phong_study.is_study
                                for s in ob.material_slots):
            continue
        if ob not in counts:
            mesh = ob.evaluated_get(depsgraph).to_mesh()
            try:
                mesh.calc_loop_triangles()
                counts[ob] = len(mesh.loop_triangles)
            finally:
                ob.evaluated_get(depsgraph).to_mesh_clear()
        total += counts[ob]
    return total


def _with_instanced(context):
    """The selected objects, an instancer (a collection instance, an object with geometry-nodes
    instances or particles) standing for the mesh objects it instances in the render: they are
    what its instances show (``instances.instanced_meshes``). An instancer that is not a mesh
    (an empty), or whose instances come from geometry nodes, is left out; a mesh that
    instances its children or particles stays (it may draw its own faces too)."""
    from . import instances
    selected = list(context.selected_objects)
    parents, instanced = instances.instanced_meshes(context.scene, selected)
    kept = [ob for ob in selected if ob not in parents
            or (ob.type == "MESH" and not instances.by_modifier(ob))]
    return kept + [ob for ob in instanced if ob not in kept]


class PHONG_OT_apply_study(Operator):
    """Give the selected mesh objects a Phong Study material; their own materials are
    remembered and Restore puts them back"""

    bl_idname = "phong.apply_study"
    bl_label = "Apply Study"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import study
        from .preflight import StudyError, preflight
        objects = _with_instanced(context)
        try:
            if _refused(self, preflight(context.scene, objects, None)):
                return {"CANCELLED"}
            messages = study.apply_study(objects, context.scene)
        except StudyError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Exception as exc:  # a builder failed: apply_study undid its changes first
            self.report({"ERROR"}, f"Building the study material failed, nothing was changed: "
                                   f"{exc}")
            return {"CANCELLED"}
        _report_all(self, messages)
        return {"FINISHED"}


class PHONG_OT_restore(Operator):
    """Put the selected objects' original materials back and remove the study material"""

    bl_idname = "phong.restore"
    bl_label = "Restore Originals"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import study
        from .preflight import StudyError
        try:
            messages = study.restore_study(_with_instanced(context))
        except StudyError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        _report_all(self, messages)
        return {"FINISHED"}


class PHONG_OT_set_mode(Operator):
    """Switch every study material on the selected objects to this shading mode"""

    bl_idname = "phong.set_mode"
    bl_label = "Set Shading Mode"
    bl_options = {"REGISTER", "UNDO"}

    mode: EnumProperty(name="Mode", items=properties.SHADING_MODES, default="PHONG")

    @classmethod
    def description(cls, context, props):
        # The tooltip of each of the three buttons: the docstring, with what its mode does.
        return f"{_MODE_DESCRIPTIONS[props.mode]}. {cls.__doc__}"

    def execute(self, context):
        from .preflight import study_materials
        materials = study_materials(context.selected_objects)
        if not materials:
            self.report({"ERROR"}, "No selected object shows a Phong Study material: select "
                                   "objects and click Apply Study first")
            return {"CANCELLED"}
        for material in materials:
            if material.phong_study.shading_mode != self.mode:
                material.phong_study.shading_mode = self.mode  # its update rebuilds the tree
        self.report({"INFO"}, f"{len(materials)} material(s) now "
                              f"{variants.label(variants.MODES, self.mode)}")
        return {"FINISHED"}


class _SteppedOperator:
    """A long operator in steps, with progress a person can see.

    ``_start(context)`` checks the input (reporting and returning None when it is bad) and
    returns a generator that does the work, yielding ``(done, total, text)`` after each step and
    returning the operator's result set. ``execute`` (scripts, ``--background``) runs it
    through; ``invoke`` (a click) runs one step per timer event, so Blender redraws in between:
    a progress bar in the Phong tab, the step in the status bar, the progress cursor. Esc
    cancels between steps; the generator's ``finally`` puts the user's state back either way.

    The render operators name their folder inside the output folder (``subdir``) and write
    ``_steps_of(context, stage, out_dir, render_study, materials)``; the shared checks run first
    (``_prepare_render``). Everything is written into ``stage`` (``render.Staging`` of the
    output folder; ``out_dir`` is the subdir inside it) and appears in the user's folder only
    when ``_steps_of`` commits it after its last file: a failed or cancelled render leaves the
    folder exactly as it was.
    """

    subdir = RENDER_SUBDIR
    #: Whether the render is verified (the preflight then checks what the evaluator needs).
    verifies = False

    def _start(self, context):
        from . import last_result
        prepared = _prepare_render(self, context, verify=self.verifies)
        if prepared is None:
            return None
        # What the picture depends on, taken before the render changes anything: Last Result
        # compares it with the scene later (last_result.stale_reason).
        self._key = last_result.study_key(context.scene)
        return self._staged_steps(context, *prepared)

    def _staged_steps(self, context, base, render_study, materials):
        import os

        from .render import Staging
        with Staging(base) as stage:  # not committed by _steps_of: removed, whatever ended it
            out_dir = stage.path(self.subdir)
            os.makedirs(out_dir)
            return (yield from self._steps_of(context, stage, out_dir, render_study,
                                              materials))

    def execute(self, context):
        steps = self._start(context)
        if steps is None:
            return {"CANCELLED"}
        progress = _Progress(context, self.bl_label)
        try:
            while True:
                try:
                    progress.show(*next(steps))
                except StopIteration as stop:
                    return stop.value
        finally:
            steps.close()
            progress.end()

    def invoke(self, context, event):
        steps = self._start(context)
        if steps is None:
            return {"CANCELLED"}
        self._steps = steps
        self._progress = _Progress(context, self.bl_label)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            step = context.window_manager.phong_study.step
            self._finish(context)
            # Said where the click was (under the buttons), in the Info log and the status
            # bar: what stopped, and that nothing was kept.
            message = f"{self.bl_label} cancelled ({step or 'starting'}): nothing was written"
            context.window_manager.phong_study.notice = message
            self.report({"WARNING"}, message)
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}  # the study is being rendered: no edits meanwhile
        try:
            self._progress.show(*next(self._steps))
        except StopIteration as stop:
            self._finish(context)
            return stop.value
        except Exception:
            self._finish(context)
            raise
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        context.window_manager.event_timer_remove(self._timer)
        self._steps.close()
        self._progress.end()


class _Progress:
    """Progress of a stepped operator: ``window_manager.phong_study`` (drawn as a bar in the
    Phong tab), the status bar text and the progress cursor (``progress_begin/update/end``)."""

    def __init__(self, context, label):
        self.context = context
        self.label = label
        self.wm = context.window_manager
        self.wm.progress_begin(0, 100)
        self.wm.phong_study.task = label
        self.wm.phong_study.notice = ""
        self.wm.phong_study.progress = 0.0
        self.wm.phong_study.step = "Starting"
        self._redraw()

    def show(self, done, total, text):
        factor = done / total if total else 1.0
        self.wm.phong_study.progress = factor
        self.wm.phong_study.step = text
        self.wm.progress_update(int(100 * factor))
        self._redraw(f"{self.label}: {text} ({done}/{total}) · Esc to cancel")

    def end(self):
        self.wm.phong_study.task = ""
        self.wm.phong_study.step = ""
        self.wm.progress_end()
        self._redraw(None)

    def _redraw(self, status=False):
        workspace = getattr(self.context, "workspace", None)
        if status is not False and workspace is not None:
            workspace.status_text_set(status)
        screen = getattr(self.context, "screen", None)
        for area in (screen.areas if screen is not None else ()):
            if area.type in ("VIEW_3D", "PROPERTIES"):
                area.tag_redraw()


class PHONG_OT_render_study(_SteppedOperator, Operator):
    """Render the study objects in their current shading mode with the study's render
    settings, and write the evaluator's scene files next to the render"""

    bl_idname = "phong.render_study"
    bl_label = "Render Study"
    bl_options = {"REGISTER", "UNDO"}
    subdir = RENDER_SUBDIR

    def _steps_of(self, context, stage, out_dir, render_study, materials):
        scene = context.scene
        yield 0, 1, f"Rendering {_modes_label(materials)}"
        try:
            seconds, path = _timed_render(self, render_study, scene, out_dir)
            stage.commit()
        except Exception as exc:
            self.report({"ERROR"}, f"The study render of scene '{scene.name}' failed: {exc}")
            return {"CANCELLED"}
        path = stage.final(path)
        from . import last_result
        last_result.record(scene, last_result.RENDER, self._key, render_time=seconds,
                           render_path=path)
        self.report({"INFO"}, f"Rendered {_modes_label(materials)} in {seconds:.2f} s: {path}")
        return {"FINISHED"}


class PHONG_OT_render_comparison(_SteppedOperator, Operator):
    """Render the study in flat, Gouraud and Phong shading and put the three side by side
    in one image, each labelled with its mode, its lighting evaluations and its render time
    (the median of 3 warm renders)"""

    bl_idname = "phong.render_comparison"
    bl_label = "Render Comparison"
    bl_options = {"REGISTER", "UNDO"}
    subdir = COMPARISON_SUBDIR

    def _steps_of(self, context, stage, out_dir, render_study, materials):
        import os

        from blender_phong import cost

        from . import comparison
        scene = context.scene
        triangles = _triangles(scene)
        backend = "osl" if materials and all(m.phong_study.backend == "OSL"
                                             for m in materials) else "nodes"
        modes = [ident for ident, _, _ in properties.SHADING_MODES]
        saved = {m.name: m.phong_study.shading_mode for m in materials}
        total = len(modes) + 1
        tiles, seconds_in_all = [], 0.0
        try:
            for k, mode in enumerate(modes):
                yield k, total, f"Rendering {variants.label(variants.MODES, mode)}"
                for material in materials:
                    if material.phong_study.shading_mode != mode:
                        material.phong_study.shading_mode = mode
                seconds, path = _timed_render(self, render_study, scene,
                                              os.path.join(out_dir, mode.lower()),
                                              warm=cost.WARM_RENDERS)
                seconds_in_all += cost.median_seconds(seconds)  # the labelled time
                rgb = comparison.load_linear_rgb(path)
                tiles.append((rgb, cost.mode_label(
                    variants.label(variants.MODES, mode), mode, triangles,
                    cost.covered_pixels(rgb), seconds, backend)))
            yield len(modes), total, "Composing the comparison image"
            target = stage.path(COMPARISON_IMAGE)
            comparison.write_comparison(tiles, target)
            stage.commit()
        except Exception as exc:
            self.report({"ERROR"}, f"The comparison of scene '{scene.name}' failed: {exc}")
            return {"CANCELLED"}
        finally:
            # The user's modes come back whatever happened, a cancel included.
            for material in materials:
                if material.phong_study.shading_mode != saved[material.name]:
                    material.phong_study.shading_mode = saved[material.name]
        target = stage.final(target)
        from . import last_result
        last_result.record(scene, last_result.COMPARISON, self._key, comparison_path=target,
                           render_time=seconds_in_all)
        self.report({"INFO"}, "Comparison: " + "; ".join(", ".join(label) for _, label in tiles)
                    + f": {target}")
        return {"FINISHED"}


class PHONG_OT_verify(_SteppedOperator, Operator):
    """Render the study, evaluate the formula without Blender and compare: shows the verdict,
    the max error, the share of pixels within tolerance and the render time, and writes a
    report with a heat-map"""

    bl_idname = "phong.verify"
    bl_label = "Verify"
    bl_options = {"REGISTER", "UNDO"}
    subdir = VERIFY_SUBDIR
    verifies = True

    def _start(self, context):
        from . import verify
        try:
            verify.check_evaluator()  # before the render: what to install, at once
        except verify.VerifyError as exc:
            self.report({"ERROR"}, str(exc))
            return None
        return super()._start(context)

    def _steps_of(self, context, stage, out_dir, render_study, materials):
        from . import verify
        scene = context.scene
        settings = scene.phong_study
        yield 0, 2, f"Rendering {_modes_label(materials)}"
        render = scene.render
        samples = (render.resolution_x * render.resolution_y
                   * (render.resolution_percentage / 100) ** 2 * settings.aa_samples)
        try:
            # The evaluator's child imports while Blender renders; whatever ends this step
            # (a failed render, Esc: the generator is closed) ends the child too.
            child = verify.WarmChild(int(samples))
        except verify.VerifyError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        with child:
            try:
                seconds, _ = _timed_render(self, render_study, scene, out_dir)
            except Exception as exc:
                self.report({"ERROR"},
                            f"The study render of scene '{scene.name}' failed: {exc}")
                return {"CANCELLED"}
            yield 1, 2, "Evaluating the formula and comparing"
            try:
                # The render is complete: it moves into place (an Esc before this point leaves
                # the folder as it was), and the evaluator checks it there, as `blender-phong
                # verify` checks a finished `blender-phong render`, so its report names the
                # final files.
                stage.commit()
                result = verify.run_verify(stage.final(out_dir),
                                           properties.effective_tolerance(settings),
                                           reference_exr=settings.reference_exr, child=child)
            except (verify.VerifyError, OSError) as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        from . import last_result
        last_result.record(scene, last_result.VERIFY, self._key, passed=result.passed,
                           max_error=result.max_error, within_share=result.within_share,
                           render_time=seconds, report_path=result.report_path,
                           summary=result.summary)
        level = "INFO" if result.passed else "WARNING"
        path = result.raw.get("evaluator")
        self.report({level}, f"Verify {result.summary} (render {seconds:.2f} s"
                    + (f", evaluator: {path})" if path else ")"))
        return {"FINISHED"}


class PHONG_OT_export_handout(Operator):
    """Write a handout of this study for students' own renderers: scene.json (camera matrices
    C, P, D, lights, materials), meshes/*.obj and a README in a new handout folder of the
    output folder, and the reference images beside it in handout-instructor (keep those)"""

    bl_idname = "phong.export_handout"
    bl_label = "Export Handout"
    # it writes files only; on the undo stack as every study operator is (an empty step)
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import export, handout_export, preflight
        scene = context.scene
        try:
            base = preflight.output_folder(scene)
            out = handout_export.export_handout(scene, base)
        except (preflight.StudyError, export.ExportError,
                handout_export.HandoutExportError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Handout written to {out} (references in {out}-instructor)")
        return {"FINISHED"}


class PHONG_OT_open_folder(Operator):
    """Open the folder of the last result's file in the system's file manager"""

    bl_idname = "phong.open_folder"
    bl_label = "Open Folder"
    bl_options = {"INTERNAL"}

    path: StringProperty(name="Path", subtype="FILE_PATH", options={"SKIP_SAVE"})

    @classmethod
    def description(cls, context, props):
        import os
        return f"{cls.__doc__}: {os.path.dirname(props.path)}"

    def execute(self, context):
        import os
        folder = os.path.dirname(bpy.path.abspath(self.path))
        if not os.path.isdir(folder):
            self.report({"ERROR"}, f"The folder {folder} is gone")
            return {"CANCELLED"}
        # Blender's own: the file manager the system opens folders with.
        return bpy.ops.wm.path_open(filepath=folder)


class PHONG_OT_copy_path(Operator):
    """Copy the full path of the last result's file, to paste it anywhere"""

    bl_idname = "phong.copy_path"
    bl_label = "Copy Path"
    bl_options = {"INTERNAL"}

    path: StringProperty(name="Path", subtype="FILE_PATH", options={"SKIP_SAVE"})

    @classmethod
    def description(cls, context, props):
        return f"{cls.__doc__}: {props.path}"

    def execute(self, context):
        path = bpy.path.abspath(self.path)
        context.window_manager.clipboard = path
        self.report({"INFO"}, f"Copied {path}")
        return {"FINISHED"}


class PHONG_OT_study_view(Operator):
    """Show the viewport in the study's colours again: Standard view transform, no look,
    exposure 0, gamma 1, no curves, sRGB display"""

    bl_idname = "phong.study_view"
    bl_label = "Study View"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import view_settings
        message = view_settings.apply(context.scene)
        self.report({"INFO"}, message or "The viewport already shows the study's colours")
        return {"FINISHED"}


classes = (
    PHONG_OT_apply_study,
    PHONG_OT_restore,
    PHONG_OT_set_mode,
    PHONG_OT_render_study,
    PHONG_OT_render_comparison,
    PHONG_OT_verify,
    PHONG_OT_export_handout,
    PHONG_OT_open_folder,
    PHONG_OT_copy_path,
    PHONG_OT_study_view,
)


# Blender's own helper: registers ``classes`` in order, unregisters them in reverse.
register, unregister = bpy.utils.register_classes_factory(classes)

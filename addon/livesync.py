"""Applied studies stay on the scene's lights, live, and keep working when the extension is
disabled, enabled again or upgraded.

- **Live lights.** A study material records the lights it was built for
  (``material.phong_study.light_set``, written by ``builders.build_study``). After every
  depsgraph update that touches a light, a collection or the scene, names a deleted object, or
  after which the file holds another number of objects, :func:`sync_study_lights`
  compares that with the scene's rendered study lights (``livelinks.study_lights``) and
  rebuilds the materials that differ: a light added, deleted, hidden, excluded, relinked,
  renamed or changed in type is followed in the viewport and the render with no click. The
  handler is cheap: it keeps the scene's light objects and walks the scene's objects again only
  when their number or a collection changed, so an ordinary update (a light moved) costs the
  lights and the collections (``livelinks.light_inputs``); only when those changed is the
  render depsgraph asked again which lights render (a probe render: ``visibility``), and the
  materials are looked at only when the set changed. It
  never recurses (a flag while it rebuilds, and the rebuild's own update finds nothing to do),
  does nothing while a render runs, and is ``persistent`` so it survives file loads; after
  undo, redo and a file load the materials are compared again (the recorded set travels with
  them).
- **Disable, enable.** The study's drivers read only Blender's own properties, so disabling
  the extension changes nothing in the picture. On enable (and on every file load), drivers
  Blender had flagged invalid (a study built by an older version read the extension's own
  intensity property) are flagged valid again, and studies built for another light set, or by
  an older version (no recorded set), are rebuilt.
- **The way back.** Disabling does not restore the originals: Blender unregisters extensions
  on quit and on upgrade too, and a restore there would undo the user's study behind their
  back. The originals stay in the file (the mesh's own slots still hold them); enabling the
  extension again and clicking Restore puts them back. Disabling with a study applied says so
  in one line on the console (stderr).
"""

import sys

import bpy
from bpy.app.handlers import persistent

from . import livelinks, visibility

#: ``busy``: a rebuild is running (its own depsgraph updates must not start another);
#: ``rendering``: between render_init and render_complete / render_cancel.
_state = {"busy": False, "rendering": False}

#: Blender's study-tree node groups (nodes_phong's light groups, the geometry-nodes group).
_GROUP_PREFIX = "Phong Study"


def study_materials_in(scene):
    """The study materials shown by the scene's mesh objects and the ones its collection
    instances instance (which need not be in the scene themselves), in name order."""
    from .instances import scene_objects
    found = {slot.material for ob in scene_objects(scene) if ob.type == "MESH"
             for slot in ob.material_slots
             if slot.material is not None and slot.material.phong_study.is_study}
    return sorted(found, key=lambda m: m.name)


def stale_materials(scene):
    """The scene's study materials whose light blocks are not the scene's study lights."""
    signature = livelinks.light_signature(livelinks.study_lights(scene))
    return [m for m in study_materials_in(scene) if m.phong_study.light_set != signature]


def sync_study_lights(scene):
    """Rebuild the study materials of ``scene`` built for another set of lights. Returns the
    names of the materials rebuilt, or None when it cannot look now (a rebuild is running, or
    a caller is changing several study values and builds once afterwards:
    ``properties.deferred_rebuilds``)."""
    from .properties import _deferred, rebuild_material

    if _state["busy"] or _deferred[0]:
        return None
    stale = stale_materials(scene)
    if not stale:
        return []
    rebuilt = []
    _state["busy"] = True
    try:
        for material in stale:
            if material.phong_study.backend == "OSL" and not bpy.app.build_options.cycles_osl:
                continue  # nothing to build with; a render refuses it with the reason
            try:
                rebuild_material(material, scene)
            except ValueError as exc:  # the panels and preflight name the cause
                print(f"Phong Study: material '{material.name}' was not rebuilt: {exc}")
                continue
            rebuilt.append(material.name)
    finally:
        _state["busy"] = False
    return rebuilt


def revalidate_study_drivers():
    """Flag valid again the drivers of every study tree Blender had flagged invalid; returns
    how many there were."""
    flagged = 0
    trees = [m.node_tree for m in bpy.data.materials
             if m.phong_study.is_study and m.node_tree is not None]
    trees += [g for g in bpy.data.node_groups if g.name.startswith(_GROUP_PREFIX)]
    for tree in trees:
        n = livelinks.revalidate_drivers(tree)
        if n:
            tree.update_tag()
            flagged += n
    return flagged


def _what_changed(depsgraph):
    """(rescan, lights): whether the scene's set of light objects may have changed (an object
    added or deleted, a collection's contents), and whether a light or the scene was updated
    (a light's type, visibility or collection flags)."""
    rescan = _objects_changed()
    lights = False
    for update in depsgraph.updates:
        try:
            block = update.id
            if isinstance(block, bpy.types.Collection):
                rescan = True
            elif isinstance(block, bpy.types.Object):
                lights = lights or block.type == "LIGHT"
            elif isinstance(block, (bpy.types.Scene, bpy.types.Light)):
                lights = True
        except ReferenceError:
            # Measured in the real Blender's GUI: the update after an object is deleted names
            # the deleted object, whose data is gone ("StructRNA ... has been removed").
            rescan = True
    return rescan, lights


def _objects_changed():
    """Whether the file's number of objects changed since the last look (an object added or
    deleted, whatever the update names)."""
    count = len(bpy.data.objects)
    changed = count != _state.get("objects")
    _state["objects"] = count
    return changed


#: Per scene name: its light objects and their collections (the walk over the scene's objects,
#: redone only when :func:`_what_changed` says so) and the light set of the last check.
#: Python references to Blender data do not survive undo or a file load, so both clear it.
_cache = {"candidates": {}, "signature": {}}


def _forget():
    _cache["candidates"].clear()
    _cache["signature"].clear()
    livelinks.forget()


def _check(scene, rescan):
    """Sync ``scene`` when its light set may differ from the last check's. Costs the scene's
    lights and collections, not its objects, unless ``rescan`` (measured:
    benchmarks/bench_live_lights.py)."""
    key = scene.name
    if rescan or key not in _cache["candidates"]:
        _cache["candidates"][key] = livelinks.scene_light_objects(scene)
    try:
        lights = livelinks.study_lights(scene, _cache["candidates"][key])
    except ReferenceError:  # a light deleted since the walk
        _cache["candidates"][key] = livelinks.scene_light_objects(scene)
        lights = livelinks.study_lights(scene, _cache["candidates"][key])
    signature = livelinks.light_signature(lights)
    if signature == _cache["signature"].get(key):
        return
    if sync_study_lights(scene) is not None:
        _cache["signature"][key] = signature


def _rendering():
    return _state["rendering"] or bpy.app.is_job_running("RENDER")


@persistent
def _on_depsgraph_update(scene, depsgraph):
    if _state["busy"] or _rendering() or visibility.probing():
        return
    rescan, lights = _what_changed(depsgraph)
    if rescan or lights:
        _check(scene, rescan)


def _later(fn, *args):
    """``fn(*args)`` now in a script (``--background``, the bpy module: no event loop, and the
    caller reads the result next), else from a one-shot timer: after a file load, undo or redo
    (and at registration) which lights render may need a probe render
    (``livelinks.rendered_lights``), which waits until Blender has finished loading. (After a
    depsgraph update the check runs at once: measured in the real Blender's GUI,
    tests/real_blender/test_real_travel.py, a probe from inside the update works, and a timer
    lagged behind the next edit.)"""
    if bpy.app.background:
        fn(*args)
        return
    names = [getattr(a, "name", a) for a in args]

    def run():
        resolved = [bpy.data.scenes.get(n) if isinstance(a, bpy.types.Scene) else a
                    for a, n in zip(args, names)]
        if all(r is not None for r in resolved) and not _rendering():
            try:
                fn(*resolved)
            except (ReferenceError, AttributeError):  # the data went away (or is not there
                pass                                  # yet): the next update looks again
        return None
    bpy.app.timers.register(run, first_interval=0.0)


@persistent
def _on_undo_redo(scene, *_args):
    _forget()
    if not _rendering():
        _later(sync_study_lights, scene)


@persistent
def _on_load_pre(*_args):
    _forget()


@persistent
def _on_load(*_args):
    _forget()
    _later(_refresh_all)


@persistent
def _on_render_start(*_args):
    _state["rendering"] = True


@persistent
def _on_render_end(*_args):
    _state["rendering"] = False


def _refresh_all():
    revalidate_study_drivers()
    for scene in bpy.data.scenes:
        sync_study_lights(scene)


_HANDLERS = (
    ("depsgraph_update_post", _on_depsgraph_update),
    ("undo_post", _on_undo_redo),
    ("redo_post", _on_undo_redo),
    ("load_pre", _on_load_pre),
    ("load_post", _on_load),
    ("render_init", _on_render_start),
    ("render_complete", _on_render_end),
    ("render_cancel", _on_render_end),
)


def _refresh_later():
    try:
        _later(_refresh_all)
    except AttributeError:  # still no data to read: the next file load refreshes
        pass
    return None  # a one-shot timer


def register():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)
    try:
        _later(_refresh_all)
    except AttributeError:
        # Blender registers extensions at start-up before there is data to read
        # (bpy.data is restricted then): refresh once the event loop runs.
        bpy.app.timers.register(_refresh_later, first_interval=0.0)


def unregister():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)
    _state["rendering"] = False
    _forget()
    try:
        applied = sum(1 for ob in bpy.data.objects if ob.phong_study.applied)
    except AttributeError:
        return
    if applied:
        print(f"Phong Study: disabled with the study applied to {applied} object(s); they keep "
              "rendering the study. To get their own materials back, enable Phong Study again "
              "and click Restore (Phong tab).", file=sys.stderr, flush=True)

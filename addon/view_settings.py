"""The viewport shows the formula: Apply Study sets the scene's view transform to Standard, and
the last Restore puts the user's back.

Why: Blender 4.x and 5.x default to AgX (Filmic before it), a tone curve that compresses and
desaturates bright values, so what the viewport shows is not the formula's colour: a lit face of
linear value 0.5 shows as 0.46 under AgX where Standard shows sRGB(0.5) = 0.735, and the
highlight above 1 rolls off instead of clipping. Under Standard (no look, exposure 0, gamma 1,
no curves) a viewport pixel is the sRGB encoding of the linear value, the same transfer as the
evaluator's PNGs and the comparison sheets, so the viewport can be checked against the formula
(tests/real_blender/test_real_gui.py measures both). EXR renders are linear either way.

The user's settings are kept as JSON on ``scene.phong_study.saved_view`` and put back when the
last study object is restored, unless the user has chosen other view settings meanwhile (then
theirs stay).
"""

import json

#: What the study shows the viewport with.
STUDY_VIEW = {"view_transform": "Standard", "look": "None", "exposure": 0.0, "gamma": 1.0,
              "use_curve_mapping": False}


def _current(scene):
    vs = scene.view_settings
    return {name: getattr(vs, name) for name in STUDY_VIEW}


def apply(scene):
    """Set the study's view settings; returns a message for the user, or None if nothing
    changed."""
    settings = scene.phong_study
    current = _current(scene)
    if current == STUDY_VIEW:
        return None
    if not settings.saved_view:
        settings.saved_view = json.dumps(current)
    vs = scene.view_settings
    for name, value in STUDY_VIEW.items():
        setattr(vs, name, value)
    return (f"View transform set to Standard (was {current['view_transform']}) so the viewport "
            "shows the formula's colours; Restore puts it back")


def restore(scene):
    """Put the user's view settings back (the last study object was restored). Returns a
    message, or None when there was nothing to put back."""
    settings = scene.phong_study
    if not settings.saved_view:
        return None
    saved = json.loads(settings.saved_view)
    settings.saved_view = ""
    if _current(scene) != STUDY_VIEW:
        return None  # the user chose other view settings meanwhile: theirs stay
    vs = scene.view_settings
    for name, value in saved.items():
        try:
            setattr(vs, name, value)
        except (TypeError, ValueError):  # a look or transform this config no longer has
            pass
    return f"View transform back to {saved['view_transform']}"

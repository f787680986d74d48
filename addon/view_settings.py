"""The viewport shows the formula: Apply Study sets the scene's view transform to Standard, and
the last Restore puts the user's back.

Why: Blender 4.x and 5.x default to AgX (Filmic before it), a tone curve that compresses and
desaturates bright values, so what the viewport shows is not the formula's colour: a lit face of
linear value 0.5 shows as 0.46 under AgX where Standard shows sRGB(0.5) = 0.735, and the
highlight above 1 rolls off instead of clipping. Under Standard (no look, exposure 0, gamma 1,
no curves) a viewport pixel is the sRGB encoding of the linear value, the same transfer as the
evaluator's PNGs and the comparison sheets, so the viewport can be checked against the formula
(tests/real_blender/test_real_gui.py measures both). EXR renders are linear either way.

When the user changes them while the study is applied, the Phong tab says which setting
differs (``differences``) and offers the Study View button (``apply``) to put them back.

The user's settings are kept as JSON on ``scene.phong_study.saved_view`` and put back when the
last study object is restored, unless the user has chosen other view settings meanwhile (then
theirs stay).
"""

import json

#: What the study shows the viewport with (view_settings; the display device is apart).
STUDY_VIEW = {"view_transform": "Standard", "look": "None", "exposure": 0.0, "gamma": 1.0,
              "use_curve_mapping": False}
#: Blender 4.3+ also has a white balance in the view settings: off for the study.
STUDY_VIEW_OPTIONAL = {"use_white_balance": False}
#: The display the study's sRGB encoding is for (set before the view transform: a display
#: device has view transforms of its own).
STUDY_DISPLAY = "sRGB"

#: How the panel names each setting that differs from the study's.
_NAMES = {"display_device": "display", "view_transform": "view transform", "look": "look",
          "exposure": "exposure", "gamma": "gamma", "use_curve_mapping": "curves",
          "use_white_balance": "white balance"}


def _study(scene):
    """The study's values of the settings this Blender has, display device first."""
    vs = scene.view_settings
    wanted = {"display_device": STUDY_DISPLAY, **STUDY_VIEW}
    wanted.update({k: v for k, v in STUDY_VIEW_OPTIONAL.items() if hasattr(vs, k)})
    return wanted


def _get(scene, name):
    owner = scene.display_settings if name == "display_device" else scene.view_settings
    return getattr(owner, name)


def _set(scene, name, value):
    owner = scene.display_settings if name == "display_device" else scene.view_settings
    setattr(owner, name, value)


def _current(scene):
    return {name: _get(scene, name) for name in _study(scene)}


def differences(scene):
    """The settings (as the panel names them: "view transform", "look"...) in which the
    viewport is not shown as the study shows it; empty when it is the formula's colours."""
    current, wanted = _current(scene), _study(scene)
    return [_NAMES[name] for name, value in wanted.items()
            if (abs(current[name] - value) > 1e-6 if isinstance(value, float)
                else current[name] != value)]


def apply(scene):
    """Set the study's view settings; returns a message for the user, or None if nothing
    changed."""
    settings = scene.phong_study
    current = _current(scene)
    if not differences(scene):
        return None
    if not settings.saved_view:
        settings.saved_view = json.dumps(current)
    for name, value in _study(scene).items():
        _set(scene, name, value)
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
    if differences(scene):
        return None  # the user chose other view settings meanwhile: theirs stay
    # The display device first (it has view transforms of its own), as _study orders them.
    for name in sorted(saved, key=lambda n: n != "display_device"):
        try:
            _set(scene, name, saved[name])
        except (TypeError, ValueError, AttributeError):  # a look or transform this config lacks
            pass
    return f"View transform back to {saved['view_transform']}"

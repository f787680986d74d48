"""The OSL backend's source generation (addon/builders/osl_source.py), without Blender: the
module is loaded from its file with bpy made unimportable, and every constant the generated
shaders compare against is the value in blender_phong/tolerances.py."""

from __future__ import annotations

import importlib.util
import itertools
import re
import sys
from pathlib import Path

import pytest

from blender_phong import tolerances, variants

SOURCE = Path(__file__).resolve().parents[1] / "addon" / "builders" / "osl_source.py"
MODES = ("FLAT", "GOURAUD", "PHONG")
MODELS = ("PHONG", "BLINN")


@pytest.fixture(scope="module")
def osl_source():
    saved = sys.modules.get("bpy", False)
    sys.modules["bpy"] = None            # `import bpy` raises ImportError meanwhile
    try:
        spec = importlib.util.spec_from_file_location("phong_study_osl_source", SOURCE)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        if saved is False:
            del sys.modules["bpy"]
        else:
            sys.modules["bpy"] = saved
    return module


LIGHTS = [{"name": "Lamp", "type": "POINT", "attenuation": True},
          {"name": "Sun", "type": "SUN", "attenuation": False},
          {"name": "Bulb", "type": "POINT", "attenuation": False}]


def all_sources(osl_source):
    """Every combination of mode, model, p = 0 or not, term subset and light set."""
    subsets = [tuple(t for i, t in enumerate(variants.TERMS) if mask >> i & 1)
               for mask in range(8)]
    for mode, model, zero, terms, n in itertools.product(MODES, MODELS, (False, True), subsets,
                                                          (0, 1, 3)):
        yield (mode, model, zero, terms, n), osl_source.generate_source(
            mode, terms, model, zero, LIGHTS[:n], title="t")


def defines(source):
    return {m.group(1): m.group(2)
            for m in re.finditer(r"^#define (\w+) (\S+)$", source, re.M)}


def test_osl_source_needs_no_blender(osl_source):
    """Loaded with bpy unimportable (the fixture): it generates a shader all the same."""
    assert osl_source.OUTPUTS == ("Color", "ambient", "diffuse", "specular")
    assert "shader phong_study_phong(" in osl_source.generate_source(
        "PHONG", variants.TERMS, "PHONG", False, LIGHTS)


def test_every_constant_is_the_tolerance_value_exactly(osl_source):
    want = {"PHONG_STUDY_LIGHT_AT_POINT": tolerances.LIGHT_AT_POINT,
            "PHONG_STUDY_DEGENERATE_NORMAL_SQ": tolerances.DEGENERATE_NORMAL_SQ,
            "PHONG_STUDY_ZERO_NORMAL_LENGTH": tolerances.ZERO_NORMAL_LENGTH}
    for key, source in all_sources(osl_source):
        got = defines(source)
        assert {k: float(v) for k, v in got.items()} == want, key
        # Each is defined before its first use, and every PHONG_STUDY_ name used is defined.
        used = set(re.findall(r"\bPHONG_STUDY_[A-Z_]+\b", source))
        assert used <= set(got), (key, used - set(got))
        body = source.split("\n#define ")[-1].split("\n", 1)[1]
        assert "#define" not in body and not set(re.findall(r"\bPHONG_STUDY_[A-Z_]+\b",
                                                             source[:source.index("#define")]))


def test_a_changed_tolerance_reaches_the_shader(osl_source, monkeypatch):
    monkeypatch.setitem(osl_source.CONSTANTS, "PHONG_STUDY_LIGHT_AT_POINT", 2.5e-9)
    source = osl_source.generate_source("PHONG", ("diffuse",), "PHONG", False, LIGHTS[:1])
    assert "#define PHONG_STUDY_LIGHT_AT_POINT 2.5e-09" in source
    assert float(defines(source)["PHONG_STUDY_LIGHT_AT_POINT"]) == 2.5e-9


def test_no_template_or_generated_body_writes_a_tolerance_literal(osl_source):
    """The values live in tolerances.py only: no template spells them out."""
    literals = {repr(v) for v in (tolerances.LIGHT_AT_POINT, tolerances.DEGENERATE_NORMAL_SQ,
                                  tolerances.ZERO_NORMAL_LENGTH)}
    for path in Path(osl_source.OSL_DIR).glob("*.osl"):
        text = path.read_text()
        assert not [x for x in literals if re.search(rf"(?<![\w.]){re.escape(x)}\b", text)], path
    for key, source in all_sources(osl_source):
        body = "\n".join(ln for ln in source.splitlines() if not ln.startswith("#define"))
        assert not [x for x in literals if re.search(rf"(?<![\w.]){re.escape(x)}\b", body)], key


def test_rule_4_a_point_light_on_the_point_has_no_direction(osl_source):
    """lighting.py: at_point = d < LIGHT_AT_POINT, then ambient only. The shader's test is the
    same comparison (d == LIGHT_AT_POINT is lit in both)."""
    source = osl_source.generate_source("PHONG", variants.TERMS, "PHONG", False, LIGHTS[2:3])
    assert "vector L = d < PHONG_STUDY_LIGHT_AT_POINT ? vector(0) : to_light / d;" in source
    sun = osl_source.generate_source("PHONG", variants.TERMS, "PHONG", False, LIGHTS[1:2])
    assert "PHONG_STUDY_LIGHT_AT_POINT ?" not in sun


def test_only_what_the_scene_calls_for(osl_source):
    for (mode, model, zero, terms, n), source in all_sources(osl_source):
        lit = n and ("specular" in terms)
        assert ("pow(" in source) == bool(lit and not zero), (mode, model, zero, terms, n)
        assert ("float exponent" in source) == bool("specular" in terms and not zero)
        for term, k in osl_source.COEFFICIENT.items():
            assert (f"color {k} = 0," in source) == (term in terms)
        base = "phong_study_blinn_base" if model == "BLINN" else "phong_study_phong_base"
        other = "phong_study_phong_base" if model == "BLINN" else "phong_study_blinn_base"
        assert (f"float {base}(" in source) == bool(lit and not zero)
        assert f"float {other}(" not in source
        assert source.count("// light ") == n
        assert source.count("{") == source.count("}")

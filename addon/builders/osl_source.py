"""The OSL backend's source text: the lecture's formula as an Open Shading Language shader,
generated per study material from the templates in ``addon/osl/``. Pure text: it needs no
Blender (``tests/test_osl_source.py`` loads this file without bpy), and ``osl_builder`` compiles
its result in a Script node.

The constants the shader compares against are not written in the templates: they come from
``blender_phong.tolerances`` (the one home of every tolerance) as ``#define`` lines at the top of
every generated shader, and the templates use those names.
"""

import os
import re

from blender_phong import tolerances, variants

#: The folder of the shipped .osl templates.
OSL_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "osl")

_MODE_TEMPLATES = {"FLAT": "phong_study_flat.osl", "GOURAUD": "phong_study_gouraud.osl",
                   "PHONG": "phong_study_phong.osl"}
_LIB_TEMPLATE = "phong_study_lib.osl"

#: Outputs every generated shader has (Script node sockets).
OUTPUTS = ("Color",) + variants.TERMS

#: The shader's constants, macro name → value, each read from ``blender_phong.tolerances``.
CONSTANTS = {
    # below this distance (BU) a light sits on the point: ambient only (lighting, rule 4)
    "PHONG_STUDY_LIGHT_AT_POINT": tolerances.LIGHT_AT_POINT,
    # a Gouraud corner normal with a smaller square falls back to the face normal
    "PHONG_STUDY_DEGENERATE_NORMAL_SQ": tolerances.DEGENERATE_NORMAL_SQ,
    # a per-pixel interpolated normal shorter than this falls back to Ng
    "PHONG_STUDY_ZERO_NORMAL_LENGTH": tolerances.ZERO_NORMAL_LENGTH,
}

#: The coefficient parameter of each term (a Script node input of the same name).
COEFFICIENT = {"ambient": "k_a", "diffuse": "k_d", "specular": "k_s"}


def constants_header():
    """``#define`` lines for :data:`CONSTANTS`, exact: repr of a float reads back as itself."""
    return [f"#define {name} {float(value)!r}" for name, value in CONSTANTS.items()]


def read_template(name):
    """Text of a shipped template in ``addon/osl/``."""
    with open(os.path.join(OSL_DIR, name), encoding="utf-8") as f:
        return f.read()


def _lib_blocks(lib_text):
    """dict function name → its block's text, in file order."""
    blocks = {}
    for m in re.finditer(r"^//@ begin (\w+)\n(.*?)^//@ end\n", lib_text, re.S | re.M):
        blocks[m.group(1)] = m.group(2)
    return blocks


def _used_blocks(body, blocks):
    """The header blocks ``body`` calls, directly or through another block, in header order."""
    used = set()
    pending = [body]
    while pending:
        text = pending.pop()
        for name, block in blocks.items():
            if name not in used and re.search(rf"\b{name}\s*\(", text):
                used.add(name)
                pending.append(block)
    return [blocks[name] for name in blocks if name in used]


def light_block(i, light, terms, specular_model, exponent_zero):
    """OSL lines adding light ``i``'s terms to ``amb`` / ``dif`` / ``spe``: the formula for
    one light, at ``Pe`` with unit normal ``n`` and eye vector ``e``, from the parameters
    ``k_a``, ``k_d``, ``k_s``, ``exponent`` and ``L{i}_*``.

    light : dict with 'name', 'type' ('POINT'/'SUN'), 'attenuation' (bool)
    """
    pre = f"L{i}_"
    kind = light["type"]
    lit_terms = [t for t in terms if t in ("diffuse", "specular")]
    need_L = bool(lit_terms)
    lines = [f"// light {i}: '{light['name']}' ({kind})", "{"]
    body = []
    if kind == "SUN":
        if need_L:
            body.append(f"vector L = normalize(phong_study_euler_z({pre}rotation));")
    else:
        if need_L or light["attenuation"]:
            body.append(f"vector to_light = {pre}position - Pe;")
            body.append("float d = length(to_light);")
        if need_L:
            body.append("vector L = d < PHONG_STUDY_LIGHT_AT_POINT ? vector(0) : to_light / d;")
    body.append(f"color c = {pre}color * {pre}intensity;")
    if light["attenuation"]:
        body.append(f"c *= phong_study_attenuation(d, {pre}attenuation);")
    if "ambient" in terms:
        body.append("amb += c * k_a;")
    if lit_terms:
        body.append("float ndl = dot(n, L);")
    if "diffuse" in terms:
        body.append("dif += c * k_d * phong_study_diffuse(n, L);")
    if "specular" in terms:
        # No highlight on the unlit side (n·L ≤ 0), as in the lecture.
        if exponent_zero:
            lobe = ""
        else:
            base = ("phong_study_blinn_base" if specular_model == "BLINN"
                    else "phong_study_phong_base")
            lobe = f" * pow({base}(n, L, e), exponent)"
        body.append(f"if (ndl > 0.0) spe += c * k_s{lobe};")
    lines += ["    " + b for b in body] + ["}"]
    return lines


def _parameters(lights, terms, exponent_zero):
    """Shader parameter declarations (one per line, each ending with a comma)."""
    params = []
    if "ambient" in terms:
        params.append(f"color {COEFFICIENT['ambient']} = 0,")
    if "diffuse" in terms:
        params.append(f"color {COEFFICIENT['diffuse']} = 0,")
    if "specular" in terms:
        params.append(f"color {COEFFICIENT['specular']} = 0,")
        if not exponent_zero:
            params.append("float exponent = 1,")
    for i, light in enumerate(lights):
        pre = f"L{i}_"
        if light["type"] == "POINT":
            params.append(f"point {pre}position = 0,")
        else:
            params.append(f"vector {pre}rotation = 0,")
        params.append(f"color {pre}color = 1,")
        params.append(f"float {pre}intensity = 1,")
        if light["attenuation"]:
            params.append(f"vector {pre}attenuation = vector(1, 0, 0),")
    return params


def generate_source(mode, terms, specular_model, exponent_zero, lights, title=""):
    """The complete OSL text for one study material.

    mode : 'FLAT' | 'GOURAUD' | 'PHONG'
    terms : the present terms, a subset of ('ambient', 'diffuse', 'specular')
    specular_model : 'PHONG' | 'BLINN'
    exponent_zero : True when p = 0 (then the lobe is 1 on the lit side: no pow, no parameter)
    lights : list of dicts {'name', 'type', 'attenuation' (bool)}, in shader order
    title : a comment line naming the material
    """
    template = read_template(_MODE_TEMPLATES[mode])
    out = []
    for line in template.splitlines():
        stripped = line.strip()
        indent = line[: len(line) - len(line.lstrip())]
        if stripped == "//@ PARAMETERS":
            out += [indent + p for p in _parameters(lights, terms, exponent_zero)]
        elif stripped == "//@ LIGHTS":
            for i, light in enumerate(lights):
                out += [indent + x for x in
                        light_block(i, light, terms, specular_model, exponent_zero)]
        else:
            out.append(line)
    body = "\n".join(out) + "\n"
    header = [f"// Generated by the Phong Study add-on{': ' + title if title else ''}.",
              f"// mode {mode.lower()}, terms {', '.join(terms) or 'none'}, "
              f"specular model {specular_model.lower()}, {len(lights)} light(s).",
              "// Edit the templates in the add-on's osl/ folder, not this text: a rebuild "
              "replaces it."]
    return assemble(header, body)


def assemble(header, body):
    """The shader text: ``header`` lines with the constants' ``#define`` lines, then the
    library functions ``body`` calls (only those), then ``body``."""
    functions = _used_blocks(body, _lib_blocks(read_template(_LIB_TEMPLATE)))
    return ("\n".join(header + constants_header() + [""]) + "\n".join(functions)
            + ("\n" if functions else "") + body)

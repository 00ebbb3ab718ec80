"""Writers (and readers, for the round trip) of a :class:`~brdffit._report._targets.Target` in the renderers' files.

    .gltf  glTF 2.0, one material (pygltflib): pbrMetallicRoughness, KHR_materials_ior, KHR_materials_specular
    .mtlx  MaterialX (the MaterialX package, checked by its own ``validate()``): pbrlib's low-level nodes
    .py    a Blender script that builds a Principled BSDF (GGX distribution) from the values it carries

Colours go to linear sRGB: R, G, B channels as they are, spectral channels integrated under D65 with the CIE 1931
observer (brdffit._data._colour), one channel as a grey; the indices (n, k) of spectral channels are those of the
channels nearest 630, 532 and 465 nm. Each file carries the export's deviation from the fit in words.
"""

from __future__ import annotations

import ast
import json
import math
import os
from typing import TYPE_CHECKING

from .._files import write_atomic

if TYPE_CHECKING:  # the command line checks an export's path before it imports JAX and colour-science
    from ._targets import Deviation, Target

COLOURS = ("base_color", "specular_color", "tint")  # integrated as spectra; everything else is sampled
_RGB_WAVELENGTHS = (630.0, 532.0, 465.0)
GENERATOR = "brdffit"


def rgb(target: Target, name: str) -> list[float]:
    """Parameter ``name`` of ``target`` as three linear-sRGB numbers."""
    import numpy as np

    from .._data._colour import colour_kind, to_linear_srgb

    labels = target.channels
    if labels == ("",):
        return [float(target.per_channel[""][name])] * 3
    kind = colour_kind(labels)
    values = np.array([float(target.per_channel[c][name]) for c in labels])
    if kind is None:
        raise ValueError(f"channels {', '.join(labels)} have no colour: label them R, G, B or by wavelength in nm, or "
                         "fit one channel (--channel)")
    if kind == "rgb" or name in COLOURS:  # R, G, B put in order; a spectrum integrated
        return [float(v) for v in to_linear_srgb(values, labels)]
    wavelengths = np.array([float(c) for c in labels])
    return [float(values[np.argmin(np.abs(wavelengths - w))]) for w in _RGB_WAVELENGTHS]


def scalar(target: Target, name: str) -> float:
    """A parameter the target holds as one number (the same in every channel by construction)."""
    return float(next(iter(target.per_channel.values()))[name])


def _summary(dev: Deviation) -> dict:
    out = {k: v for k, v in dev.to_json().items() if k != "visual"}
    if dev.visual is not None:
        out["visual"] = {"adequate": dev.visual.adequate, "p95": dev.visual.delta_e["p95"], "threshold": dev.visual.threshold}
    return out


# glTF 2.0

def gltf_document(target: Target, dev: Deviation | None = None, name: str = "fitted"):
    """A pygltflib ``GLTF2`` with one material; ``roughnessFactor`` = sqrt(alpha)."""
    import pygltflib as gl

    if target.renderer != "gltf":
        raise ValueError(f"a glTF file takes the gltf target, not {target.renderer}")
    base = [min(1.0, max(0.0, v)) for v in rgb(target, "base_color")] + [1.0]
    pbr = gl.PbrMetallicRoughness(baseColorFactor=base, metallicFactor=scalar(target, "metallic"),
                                  roughnessFactor=scalar(target, "roughness"))
    extensions = {}
    if target.kind == "dielectric":
        extensions["KHR_materials_ior"] = {"ior": scalar(target, "ior")}
        extensions["KHR_materials_specular"] = {"specularFactor": scalar(target, "specular"),
                                                "specularColorFactor": rgb(target, "specular_color")}
    extras = {"brdffit": _summary(dev)} if dev is not None else {}
    material = gl.Material(name=name, pbrMetallicRoughness=pbr, extensions=extensions, extras=extras,
                           doubleSided=False)
    return gl.GLTF2(asset=gl.Asset(version="2.0", generator=GENERATOR), materials=[material],
                    extensionsUsed=sorted(extensions))


def write_gltf(path: str, target: Target, dev: Deviation | None = None) -> None:
    from pygltflib.validator import validate

    doc = gltf_document(target, dev)
    validate(doc)  # pygltflib's own checks raise on an invalid document
    write_atomic(path, doc.gltf_to_json())


def read_gltf(path: str) -> dict:
    """The material's values as a renderer reads them, alpha = roughnessFactor^2 applied once."""
    import pygltflib as gl

    mat = gl.GLTF2().load(path).materials[0]
    pbr = mat.pbrMetallicRoughness
    ext = mat.extensions or {}
    out = {"base_color": list(pbr.baseColorFactor[:3]), "metallic": pbr.metallicFactor, "roughness": pbr.roughnessFactor,
           "alpha": pbr.roughnessFactor ** 2}
    if "KHR_materials_ior" in ext:
        out["ior"] = ext["KHR_materials_ior"]["ior"]
    if "KHR_materials_specular" in ext:
        out["specular"] = ext["KHR_materials_specular"]["specularFactor"]
        out["specular_color"] = list(ext["KHR_materials_specular"]["specularColorFactor"])
    return out


# MaterialX

def _standard_libraries():
    import MaterialX as mx

    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


def _set(node, name: str, value, kind: str | None = None) -> None:
    """An input at full precision (MaterialX writes its values with 6 significant digits by default)."""
    if isinstance(value, (list, tuple)):
        kind = kind or "color3"
        text = ", ".join(repr(float(v)) for v in value)
    else:
        kind, text = "float", repr(float(value))
    node.setInputValue(name, text, kind)


def _open_pbr_document(target: Target, dev: Deviation | None, name: str):
    """surfacematerial <- open_pbr_surface; specular_roughness = sqrt(alpha)."""
    import MaterialX as mx

    doc = mx.createDocument()
    doc.importLibrary(_standard_libraries())
    shader = doc.addNode("open_pbr_surface", f"{name}_surface", "surfaceshader")
    for key in ("base_color", "specular_color"):
        _set(shader, key, rgb(target, key))
    for key in ("base_metalness", "specular_weight", "specular_roughness"):
        _set(shader, key, scalar(target, key))
    if target.kind == "dielectric":
        _set(shader, "specular_ior", scalar(target, "specular_ior"))
    _set(shader, "base_weight", 1.0)
    _set(shader, "base_diffuse_roughness", 0.0)
    _set(shader, "coat_weight", 0.0)
    material = doc.addMaterialNode(name, shader)
    if dev is not None:
        material.setDocString(dev.text)
    return doc


def materialx_document(target: Target, dev: Deviation | None = None, name: str = "fitted"):
    """A MaterialX document: for the openpbr target surfacematerial <- open_pbr_surface; for the materialx target
    surfacematerial <- surface <- layer(dielectric_bsdf, oren_nayar_diffuse_bsdf) or add(conductor_bsdf,
    oren_nayar_diffuse_bsdf), roughness (alpha, alpha) as MaterialX takes it, no remapping."""
    import MaterialX as mx

    if target.renderer == "openpbr":
        return _open_pbr_document(target, dev, name)
    if target.renderer != "materialx":
        raise ValueError(f"a MaterialX file takes the materialx or openpbr target, not {target.renderer}")
    doc = mx.createDocument()
    doc.importLibrary(_standard_libraries())
    alpha = scalar(target, "alpha")
    diffuse = doc.addNode("oren_nayar_diffuse_bsdf", f"{name}_diffuse", "BSDF")
    _set(diffuse, "color", rgb(target, "base_color"))
    _set(diffuse, "roughness", 0.0)
    # the specular node, its coloured inputs, and how it meets the diffuse (a layer over it, or a sum)
    if target.kind == "dielectric":
        node, inputs, combine, slots = ("dielectric_bsdf", {"tint": rgb(target, "tint"), "ior": scalar(target, "ior")},
                                        "layer", ("top", "base"))
    else:
        node, inputs, combine, slots = ("conductor_bsdf", {"ior": rgb(target, "n"), "extinction": rgb(target, "k")},
                                        "add", ("in1", "in2"))
    top = doc.addNode(node, f"{name}_specular", "BSDF")
    for key, value in inputs.items():
        _set(top, key, value)
    both = doc.addNode(combine, f"{name}_{combine}", "BSDF")
    both.setConnectedNode(slots[0], top)
    both.setConnectedNode(slots[1], diffuse)
    _set(top, "weight", scalar(target, "weight"))
    _set(top, "roughness", [alpha, alpha], "vector2")
    surface = doc.addNode("surface", f"{name}_surface", "surfaceshader")
    surface.setConnectedNode("bsdf", both)
    material = doc.addMaterialNode(name, surface)
    if dev is not None:
        material.setDocString(dev.text)
    return doc


def write_materialx(path: str, target: Target, dev: Deviation | None = None) -> None:
    import MaterialX as mx

    doc = materialx_document(target, dev)
    ok, why = doc.validate()
    if not ok:
        raise RuntimeError(f"the MaterialX document did not validate: {why}")
    options = mx.XmlWriteOptions()
    options.writeXIncludeEnable = False
    options.elementPredicate = lambda elem: not elem.hasSourceUri()  # the document alone, not the libraries
    write_atomic(path, mx.writeToXmlString(doc, options))


def read_materialx(path: str) -> tuple[dict, tuple[bool, str]]:
    """(the nodes' values, MaterialX's own validation of the file with the standard libraries)."""
    import MaterialX as mx

    doc = mx.createDocument()
    mx.readFromXmlFile(doc, path)
    doc.importLibrary(_standard_libraries())
    out = {}
    for node in doc.getNodes():
        for inp in node.getInputs():
            text = inp.getValueString()
            if text and inp.getType() in ("float", "color3", "vector2"):  # as written, not through float32
                values = [float(x) for x in text.split(",")]
                out[f"{node.getCategory()}.{inp.getName()}"] = values if inp.getType() != "float" else values[0]
    return out, doc.validate()


# Blender

_BLENDER_SCRIPT = '''"""Builds a Principled BSDF material fitted by brdffit. Run in Blender: blender --python {name}.py

{note}
"""
import bpy

MATERIAL = {values}


def build(values=MATERIAL, name={name!r}):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.distribution = "GGX"
    bsdf.inputs["Base Color"].default_value = (*values["base_color"], 1.0)
    bsdf.inputs["Metallic"].default_value = values["metallic"]
    bsdf.inputs["Roughness"].default_value = values["roughness"]  # Blender's alpha = Roughness^2
    bsdf.inputs["IOR"].default_value = values["ior"]
    for socket, value in (("Coat Weight", 0.0), ("Sheen Weight", 0.0), ("Diffuse Roughness", 0.0)):
        if socket in bsdf.inputs:
            bsdf.inputs[socket].default_value = value
    return mat


if __name__ == "__main__":
    build()
'''


def blender_values(target: Target) -> dict:
    if target.renderer != "principled":
        raise ValueError(f"a Blender script takes the principled target, not {target.renderer}")
    return {"base_color": [min(1.0, max(0.0, v)) for v in rgb(target, "base_color")],
            "metallic": scalar(target, "metallic"), "roughness": scalar(target, "roughness"), "ior": scalar(target, "eta")}


def write_blender(path: str, target: Target, dev: Deviation | None = None) -> None:
    name = os.path.splitext(os.path.basename(path))[0] or "fitted"
    note = (dev.text if dev is not None else "").replace('"""', "'''")
    values = json.dumps(blender_values(target), indent=4)
    write_atomic(path, _BLENDER_SCRIPT.format(name=name, note=note, values=values))


def read_blender(path: str) -> dict:
    """The values the script sets (its MATERIAL literal), alpha = Roughness^2 applied once."""
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "MATERIAL")
    values = ast.literal_eval(node.value)
    return values | {"alpha": values["roughness"] ** 2}


WRITERS = {".gltf": ("gltf", write_gltf), ".mtlx": ("materialx", write_materialx), ".py": ("principled", write_blender)}
EXTENSIONS = (".xml", ".json", *WRITERS)


def check_export_path(path: str, renderer: str | None = None) -> str:
    """The export's extension, or a ValueError naming the ones there are (and which renderer each holds)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in EXTENSIONS:
        raise ValueError(f"export to {path}: the extension picks the renderer, one of {', '.join(EXTENSIONS)}")
    default = WRITERS[ext][0] if ext in WRITERS else None
    if renderer not in (None, default) and not (ext == ".mtlx" and renderer == "openpbr"):
        raise ValueError(f"export to {path}: a {ext} file holds the {default or ext[1:]} material"
                         f"{' or openpbr' if ext == '.mtlx' else ''}, not {renderer}")
    return ext


def export(result, path: str, m=None, scene=None, floor: dict | None = None, renderer: str | None = None
           ) -> Deviation | None:
    """Write ``result`` to ``path`` by its extension (:data:`EXTENSIONS`): Mitsuba 3 XML, plain JSON, glTF, MaterialX,
    a Blender script. For the last three, the exported material's deviation from the fit at ``m``'s directions and
    its visual verdict against ``m`` (returned, and written into the file). ``renderer`` 'openpbr' writes a
    ``.mtlx`` as an ``open_pbr_surface`` (the default there is pbrlib's low-level nodes)."""
    ext = check_export_path(path, renderer)
    if ext == ".xml":
        from ._export import to_mitsuba_xml

        write_atomic(path, to_mitsuba_xml(result))
        return None
    if ext == ".json":
        from .._fit._results import json_default
        from ._export import to_plain_json

        write_atomic(path, json.dumps(to_plain_json(result), indent=2, default=json_default))
        return None
    from ._targets import deviation, to_target

    default, writer = WRITERS[ext]
    target = to_target(result, renderer or default)
    if not all(math.isfinite(float(v)) for p in target.per_channel.values() for v in p.values()):
        raise ValueError(f"export to {path}: the fit has no finite parameters to export")
    dev = deviation(result, target, m, scene, floor)
    writer(path, target, dev)
    return dev


def fit_from_json(payload: dict):
    """The parameters of a fit JSON (``brdffit fit --json``) as a FitResult that exports and predicts (its errors,
    verdicts and noise model are not rebuilt)."""
    from .._fit._results import FitResult, ParameterEstimate

    try:
        params = {k: float(v["value"]) for k, v in payload["params"].items()}
        model = payload["model"]
    except (KeyError, TypeError) as err:
        raise ValueError(f"not a brdffit fit JSON (no {err} in it): write one with brdffit fit FILE --json FIT.json") from None
    if any(not math.isfinite(v) for v in params.values()):
        raise ValueError("the fit JSON has no finite value for some parameter: the fit failed, nothing to export")
    return FitResult(model=model, method=payload.get("method", "lsq"), converged=bool(payload.get("converged", True)),
                     message=payload.get("message", ""), estimates={k: ParameterEstimate(v) for k, v in params.items()},
                     n_samples=int(payload.get("n_samples", 0)), residual=payload.get("residual", ""), rmse=math.nan,
                     rmse_rel=math.nan, cost=math.nan, aic=math.nan, bic=math.nan, quantity=payload.get("quantity", "brdf"),
                     source=payload.get("source", ""), channels=tuple(payload.get("channels", ())),
                     components=payload.get("components", model), metadata=payload.get("metadata", {}))

"""Models by name: a preset ('blinn'), a renderer preset ('principled') or '+'-joined components, parsed once per
name. Above both brdffit._models._model (the components and the Model they assemble) and brdffit._models._presets
(the renderers' BRDFs as models), which builds on it."""

from __future__ import annotations

import functools

from ._model import COMPONENTS, PRESETS, Diffuse, Distribution, Lobe, Model, ModelError, Shadowing, Sheen
from ._presets import RENDERER_PRESETS


def _valid_names() -> str:
    return (f"presets: {', '.join(PRESETS)}; renderer presets: {', '.join(RENDERER_PRESETS)}; "
            f"components: {', '.join(COMPONENTS)}")


def model(spec: str | Model) -> Model:
    """A :class:`Model` from a preset name ('blinn') or '+'-joined components.

    Raises :class:`ModelError` naming the valid names for anything unknown, repeated within a lobe,
    a shadowing or Fresnel term with no distribution before it, or Smith shadowing on a lobe without
    a Smith Lambda.
    """
    if isinstance(spec, Model):
        return spec
    return _parse(spec)


@functools.lru_cache(maxsize=256)
def _parse(spec: str) -> Model:  # models are immutable: one per name
    text = spec.strip().lower()
    if text in RENDERER_PRESETS:
        return RENDERER_PRESETS[text]()
    if any(part.strip() in RENDERER_PRESETS for part in text.split("+")):
        raise ModelError(f"model {spec!r}: a renderer preset ({', '.join(RENDERER_PRESETS)}) is a whole BRDF and "
                         "takes no other components")
    names = [s.strip() for s in "+".join(PRESETS.get(part.strip(), part.strip()) for part in text.split("+")).split("+")]
    for nm in names:
        if nm not in COMPONENTS:
            raise ModelError(f"unknown model or component {nm!r} in {spec!r}; {_valid_names()}")
    comps = [COMPONENTS[nm]() for nm in names]
    n_lobes = sum(isinstance(c, Distribution) for c in comps)
    if n_lobes == 1:  # one lobe: the order of its terms is free, as it always was
        comps = sorted(comps, key=lambda c: not isinstance(c, (Diffuse, Distribution, Sheen)))
    diffuse, lobes, current, sheen = None, [], None, None
    for comp in comps:
        if isinstance(comp, Sheen):
            if sheen is not None:
                raise ModelError(f"model {spec!r} has two sheen components; {_valid_names()}")
            sheen = comp
        elif isinstance(comp, Diffuse):
            if diffuse is not None:
                raise ModelError(f"model {spec!r} has two diffuse components ({diffuse.name}, {comp.name}); "
                                 f"{_valid_names()}")
            diffuse = comp
        elif isinstance(comp, Distribution):
            current = {"distribution": comp}
            lobes.append(current)
        else:
            slot = "shadowing" if isinstance(comp, Shadowing) else "fresnel"
            if current is None:
                dists = ", ".join(n for n, c in COMPONENTS.items() if issubclass(c, Distribution))
                raise ModelError(f"model {spec!r}: {comp.name} belongs to a lobe and comes before any distribution "
                                 f"({dists}); put it after the distribution it belongs to")
            if slot in current:
                raise ModelError(f"model {spec!r}: a lobe has two {slot} components ({current[slot].name}, {comp.name}); "
                                 f"start another lobe with a distribution, or drop one; {_valid_names()}")
            current[slot] = comp
    return Model(diffuse, tuple(Lobe(**lobe, suffix="" if i == 0 else f"_{i + 1}") for i, lobe in enumerate(lobes)),
                 sheen)

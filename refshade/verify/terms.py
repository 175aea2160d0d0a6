"""The least-squares split of a difference onto the terms of the equation.

:func:`term_split` fits the difference, by least squares, as a combination of the images
of each term alone (emission, global ambient, and each light's ambient, diffuse and
specular), each an input substitution shaded over the reference's samples
(:class:`refshade.verify.passes.Passes`); terms whose images are nearly collinear over the
object are reported as one group, every factor with its standard error.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..lighting import EyeLight
from ..scene import Scene
from ..shading import MaterialTable, ShadingInput
from .catalogue import BLACK
from .passes import Change, Image, Passes
from .verdict import TermGroup, TermSplit


def _without_emission(data: ShadingInput) -> ShadingInput:
    """The inputs with no emission: the tables' zeroed, and no vertex colour taking its slot."""
    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, emission=np.zeros_like(t.emission))

    def slots(s: np.ndarray | None) -> np.ndarray | None:
        if s is None:
            return None
        s = s.copy()
        s[..., 3] = False
        return s

    return dataclasses.replace(data, front=table(data.front), back=table(data.back),
                               color_front=slots(data.color_front),
                               color_back=slots(data.color_back))


def keeping(*, emission: bool = False, global_ambient: bool = False,
            lights: tuple[int, ...] | None = None, light_terms: tuple[str, ...] = ()) -> Change:
    """The change that keeps only the named terms of the equation: the emission, the global
    ambient, and of the lights ``lights`` (None: all) their ``light_terms`` (ambient,
    diffuse, specular)."""
    def change(data: ShadingInput) -> ShadingInput:
        def kept_term(light: EyeLight, term: str) -> np.ndarray:
            return getattr(light, term) if term in light_terms else BLACK

        kept = [dataclasses.replace(light, ambient=kept_term(light, "ambient"),
                                    diffuse=kept_term(light, "diffuse"),
                                    specular=kept_term(light, "specular"))
                for i, light in enumerate(data.lights) if lights is None or i in lights]
        changed = data if emission else _without_emission(data)
        return dataclasses.replace(changed, lights=kept,
                                   global_ambient=data.global_ambient if global_ambient else BLACK)

    return change


MATERIAL_TERMS = {"emission": keeping(emission=True),
                  "ambient": keeping(global_ambient=True, light_terms=("ambient",)),
                  "diffuse": keeping(light_terms=("diffuse",)),
                  "specular": keeping(light_terms=("specular",))}
"""Each of a material's four colours alone, with every light (the report's term pictures)."""


def term_changes(scene: Scene) -> dict[str, Change]:
    """Each term of the equation alone, as a change of the inputs: emission, global ambient,
    light i ambient / diffuse / specular (lights counted from 1, as people count them)."""
    changes = {"emission": keeping(emission=True), "global ambient": keeping(global_ambient=True)}
    for i, light in enumerate(scene.lights):
        for term, colour in (("ambient", light.ambient), ("diffuse", light.diffuse),
                             ("specular", light.specular)):
            if colour is not None and any(colour[:3]):
                changes[f"light {i + 1} {term}"] = keeping(lights=(i,), light_terms=(term,))
    return changes


def term_images(scene: Scene, passes: Passes | None = None) -> dict[str, Image]:
    """Each term alone (:func:`term_changes`) shaded by ``passes`` (at the scene's samples
    when not given); terms that light no pixel are left out."""
    passes = Passes(scene) if passes is None else passes
    images = passes.variants({name: (change, 0) for name, change in term_changes(scene).items()})
    return {name: image for name, image in images.items() if image.any()}


ALIKE = 0.95
"""Two term images (or groups) whose cosine over the object exceeds this are one group."""
CONDITION = 30.0
"""Groups are merged, the most alike first, until the fit's condition number is under this."""


def _grouped(a: np.ndarray) -> list[list[int]]:
    """Columns of ``a`` grouped until no two groups are more alike than :data:`ALIKE` and
    the matrix of the groups' summed columns has a condition number under :data:`CONDITION`."""
    groups = [[i] for i in range(a.shape[1])]
    while len(groups) > 1:
        g = np.stack([a[:, members].sum(axis=1) for members in groups], axis=1)
        unit = g / np.maximum(np.linalg.norm(g, axis=0), 1e-300)
        cosine = np.abs(unit.T @ unit)
        np.fill_diagonal(cosine, -1.0)
        i, j = np.unravel_index(int(np.argmax(cosine)), cosine.shape)
        if cosine[i, j] <= ALIKE and np.linalg.cond(unit) < CONDITION:
            break
        groups[min(i, j)] += groups[max(i, j)]
        del groups[max(i, j)]
    return groups


def term_split(scene: Scene, ours: Image, theirs: Image, mask: np.ndarray,
               passes: Passes | None = None) -> TermSplit | None:
    """Least-squares factors of the term images over ``mask``'s unsaturated pixels, terms
    that cannot be told apart grouped (:func:`_grouped`), each factor with its standard
    error ``sqrt(s^2 (G^T G)^-1)``, ``s^2`` the residual's variance."""
    usable = mask & (ours < 1.0).all(axis=-1) & (theirs < 1.0).all(axis=-1) & (ours > 0.0).any(-1)
    if usable.sum() < 8:
        return None
    terms = term_images(scene, passes)
    if not terms:
        return None
    a = np.stack([terms[n][usable].ravel() for n in terms], axis=1)
    norms = np.linalg.norm(a, axis=0)
    seen = norms > 1e-6 * norms.max()          # a term that lights none of these pixels is left out
    names = [n for n, keep in zip(terms, seen) if keep]
    a = a[:, seen]
    b = (theirs - ours)[usable].ravel()
    groups = _grouped(a)
    g = np.stack([a[:, members].sum(axis=1) for members in groups], axis=1)
    coefficients, *_ = np.linalg.lstsq(g, b, rcond=None)
    residual = b - g @ coefficients
    total = float(b @ b)
    explained = 1.0 - float(residual @ residual) / total if total > 0 else 1.0
    variance = float(residual @ residual) / max(len(b) - len(groups), 1)
    covariance = variance * np.linalg.pinv(g.T @ g)
    errors = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    return TermSplit([TermGroup([names[i] for i in members], 1.0 + float(c), float(e))
                      for members, c, e in zip(groups, coefficients, errors)], explained)

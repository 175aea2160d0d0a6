"""The check's words, made in one place from the verdict's typed records
(:mod:`refshade.verify.verdict`): the text of ``refshade check`` and its JSON, the
sentences of a failing rule, the diagnosis and the term split. The HTML report, the
difference sheet, a pytest failure, the manifest's summary and the vertices' verdict take
them from here."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..verify.catalogue import KIND_ORDER, KINDS
from ..verify.judge import BIAS_LEVELS
from ..verify.verdict import (
    BackgroundFailure,
    BackgroundOff,
    BiasFailure,
    Explanation,
    Failure,
    Region,
    RegionFailure,
    ShareFailure,
    TermGroup,
    TermSplit,
    TileEstimate,
)

if TYPE_CHECKING:
    from ..verify.verdict import Verdict

NO_CAUSE = "no known mistake explains it"
"""No entry of the catalogue, alone or paired, is the cause (the nearest may follow)."""
NOTHING_NEAR = "nothing in the catalogue comes near"
"""No entry removes any of the judged difference."""
NO_CAUSE_FOR_REST = "no known mistake explains the rest"
"""Of a cause of part of the difference: nothing explains what is left."""
DIAGNOSIS_SKIPPED = "diagnosis skipped"
"""A failing image checked without the diagnosis."""


def signed(value: float) -> str:
    """``+1.25``, ``-0.40``, and ``+0.00`` for a value that rounds to zero (never ``-0.00``)."""
    return f"{round(value, 2) + 0.0:+.2f}"


def region_text(region: Region) -> str:
    return (f"{region.pixels} pixels in x {region.x0}..{region.x1}, y {region.y0}..{region.y1}"
            + ("" if region.eroded else " (a thin line)"))


def failure_text(failure: Failure) -> str:
    """The sentence of one rule the image (or the set of lit colours) breaks."""
    if isinstance(failure, ShareFailure):
        if failure.of == "colours":
            return (f"{100 * (1 - failure.within):.2f} % of the lit colours are off by more than "
                    f"{failure.tolerance:g} levels (at most {100 * (1 - failure.share):.1f} % may be)")
        return (f"{100 * (1 - failure.within):.2f} % of the object's pixels away from edges are "
                f"off by more than {failure.tolerance:g} levels (at most "
                f"{100 * (1 - failure.share):g} % may be)")
    if isinstance(failure, RegionFailure):
        return f"a region of wrong pixels, not a line along an edge: {region_text(failure.region)}"
    if isinstance(failure, BiasFailure):
        shift = " ".join(signed(b) for b in failure.bias)
        what = "the colours are" if failure.of == "colours" else "the object is"
        return (f"{what} shifted on average by {shift} levels (R G B; at most "
                f"{failure.bound:g} may be)")
    assert isinstance(failure, BackgroundFailure)
    return "background differs from the scene's"


def background_off_text(off: BackgroundOff, tolerance: float, bits: int | None,
                        scene: tuple[int, ...]) -> str:
    largest = f"{off.max_levels:.{0 if bits == 8 else 3}f}"
    return (f"{off.pixels} pixels off by more than {tolerance:g} levels in x "
            f"{off.x0}..{off.x1}, y {off.y0}..{off.y1}, largest {largest} levels "
            f"(yours {' '.join(map(str, off.theirs))} there, the scene's "
            f"{' '.join(map(str, scene))})")


def background_off_json(off: BackgroundOff) -> dict[str, object]:
    return {"pixels": off.pixels, "x0": off.x0, "y0": off.y0, "x1": off.x1,
            "y1": off.y1, "max_levels": round(off.max_levels, 3), "theirs": list(off.theirs)}


# -- the diagnosis ---------------------------------------------------------------------------

def share_text(e: Explanation) -> str:
    """An entry's share in percent, never rounded up to 100 when something is left."""
    percent = 100 * e.explained
    whole = f"{percent:.0f}"
    if whole == "100" and e.explained < 1.0:
        return f"{min(percent, 99.9):.1f}" if percent < 99.95 else "99.9+"
    return whole


def explanation_json(e: Explanation) -> dict[str, object]:
    out: dict[str, object] = {"id": e.id, "kind": e.kind, "explained": round(e.explained, 4),
                              "cause": e.cause, "description": e.description}
    if e.parts:
        out["parts"] = [{"id": p, "kind": KINDS[p]} for p in e.parts]
    if e.remains is not None:
        out["remains"] = failure_text(e.remains)
    if e.same_image:
        out["same_image"] = list(e.same_image)
    if e.partial:
        out["partial"] = True
        out["rest"] = {"nearest": e.rest_nearest or None, "explained": round(e.rest_explained, 4)}
    return out


def diagnosis_lines(verdict: Verdict) -> list[str]:
    """The diagnosis in words, grouped by kind: the causes, or "no known mistake explains
    it" and the nearest entries."""
    if not verdict.object_failed:
        return []
    if not verdict.diagnosed:
        return [DIAGNOSIS_SKIPPED]
    causes = verdict.causes
    lines = [] if causes else [NO_CAUSE + ("" if verdict.diagnosis else f"; {NOTHING_NEAR}")]
    shown = causes[:3] if causes else verdict.diagnosis
    for kind in KIND_ORDER:
        for e in (e for e in shown if e.kind == kind):
            role = ("hint" if kind == "hint" else "cause") if e.cause else "nearest"
            what = " + ".join(e.kinds) if e.parts else kind
            remains = "" if e.remains is None else failure_text(e.remains)
            why_not = f"; against its image the image still fails: {remains}" \
                if remains and not e.cause else ""
            if e.same_image:
                why_not += (f"; draws the same image in this scene as "
                            f"{', '.join(e.same_image)} (the image cannot tell them apart)")
            if e.partial:
                why_not = f"; the rest fails too: {remains}; " + (
                    f"nearest for the rest: {e.rest_nearest} explains "
                    f"{100 * e.rest_explained:.0f} % of it" if e.rest_nearest else NO_CAUSE_FOR_REST)
            lines.append(f"{role} ({what}): {e.id} explains {share_text(e)} % "
                         f"({e.description}){why_not}")
    return lines


# -- the term split --------------------------------------------------------------------------

def term_group_text(g: TermGroup) -> str:
    name = " + ".join(g.terms)
    said = f"{name} missing" if g.missing else f"{name} x {g.factor:.2f} +- {g.uncertainty:.2f}"
    return said if g.separable else f"{said} together (not separable in this scene)"


def split_words(split: TermSplit, limit: int = 3) -> list[str]:
    """The groups that differ most, in words: "light 2 diffuse missing", "light 1 specular
    x 0.80 +- 0.01", "... together (not separable in this scene)"
    (:meth:`~refshade.verify.verdict.TermSplit.most_changed`)."""
    return [term_group_text(g) for g in split.most_changed(limit)]


def split_json(split: TermSplit) -> dict[str, object]:
    return {"factors": {k: round(v, 4) for k, v in split.factors.items()},
            "groups": [{"terms": g.terms, "factor": round(g.factor, 4),
                        "uncertainty": round(g.uncertainty, 4), "separable": g.separable}
                       for g in split.groups],
            "explained": round(split.explained, 4), "words": split_words(split)}


def term_words(verdict: Verdict) -> list[str]:
    """The term split in words, only where no single mistake explains the image (beside a
    cause, the split's factors are noise: "global ambient x 3.38")."""
    if verdict.terms is None or any(e.cause and not e.parts for e in verdict.diagnosis):
        return []
    return split_words(verdict.terms)


# -- the verdict -----------------------------------------------------------------------------

def max_text(verdict: Verdict) -> str:
    """The largest difference as the image's precision can show it: whole levels for 8
    bits, three decimals for 16 bits and floats."""
    return f"{verdict.max_levels:.{0 if verdict.bits == 8 else 3}f}"


def reasons(verdict: Verdict) -> list[str]:
    """Each rule the image breaks, in words."""
    return [failure_text(f) for f in verdict.failures]


def report(verdict: Verdict) -> str:
    """The text of ``refshade check`` for one image."""
    v = verdict
    lines = [f"object: {v.object_pixels} pixels ({v.smooth_pixels} away from edges), "
             f"within {v.tolerance:g} levels away from edges "
             f"{100 * v.share_within:.3f} % "
             f"(needed {100 * v.share:g} %), max "
             f"{max_text(v)} levels, bias "
             f"{' '.join(signed(b) for b in v.bias)} "
             f"levels (R G B), RMSE {v.rmse:.5f}"]
    lines += [f"note: {note}" for note in v.notes]
    if v.background_pixels:
        if v.background_matches:
            lines.append(f"background: {v.background_pixels} pixels, as the scene's")
        else:
            lines.append("background differs: " + (
                background_off_text(v.background_off, v.tolerance, v.bits, v.background_scene)
                if v.background_off is not None else
                "yours {}, the scene's {}".format(" ".join(map(str, v.background_theirs)),
                                                  " ".join(map(str, v.background_scene)))))
    if v.outline_off:
        lines.append(f"outlines and colour jumps (coverage, not judged): {v.outline_off} "
                     f"of {v.outline_pixels} pixels differ by more than "
                     f"{v.tolerance:g} levels"
                     + (" beyond the envelope" if v.enveloped and v.estimated is None else ""))
    if v.regions:
        lines.append(f"largest failing region: {region_text(v.regions[0])}"
                     + (f" ({len(v.regions)} regions)" if len(v.regions) > 1 else ""))
    if v.strict:
        lines.append("compared with refshade's one render (strict)")
    elif not v.enveloped:
        lines.append("within refshade's own render (the conformance envelope not needed)")
    else:
        lines.append(f"compared with the conformance envelope: {v.renders} renders"
                     + (f" ({', '.join(v.freedoms)})" if v.freedoms else " (no freedom applies)"))
    if v.estimated is not None:
        lines.append(estimate_text(v.estimated))
    lines += [f"fails: {reason}" for reason in reasons(v)]
    if not v.passed:
        lines += diagnosis_lines(v)
        said = term_words(v)
        if said and v.terms is not None:
            lines.append(f"by terms: {', '.join(said)} (explains "
                         f"{100 * v.terms.explained:.0f} % of the object's difference)")
    lines.append("PASS" if v.passed else "FAIL")
    return "\n".join(lines)


def estimate_text(e: TileEstimate) -> str:
    """What judging on tiles (:mod:`refshade.verify.tiles`) makes of the verdict's numbers."""
    return (f"fails for certain on {e.tiles} tiles of {e.side}x{e.side} pixels ({e.judged:,} of "
            f"the {e.of:,} pixels judged), where the envelope and the diagnosis were shaded: "
            f"the share within is estimated to +-{100 * e.bound:.2f} % (1.96 standard errors), the bias and "
            "the diagnosis's shares are estimates, the maps are against refshade's render")


def as_json(verdict: Verdict, flip: float | None = None) -> dict[str, object]:
    """The verdict for machines (``flip``: FLIP's mean, where computed); the schema is in
    ``docs/check.md``."""
    v = verdict
    return {
        "passed": v.passed,
        "reasons": reasons(v),
        "tolerance": v.tolerance, "share": v.share, "bias_bound": BIAS_LEVELS,
        "image": {"precision": v.precision, "encoding": v.encoding,
                  "width": v.size[0], "height": v.size[1]},
        "object": {"pixels": v.object_pixels, "away_from_edges": v.smooth_pixels,
                   "share_within": v.share_within,
                   "max_levels": v.max_levels, "bias": list(v.bias),
                   "rmse": v.rmse, "mean_abs": v.mean_abs},
        "background": {"pixels": v.background_pixels, "matches": v.background_matches,
                       "share_within": v.background_share_within,
                       "theirs": list(v.background_theirs),
                       "scene": list(v.background_scene),
                       "off": None if v.background_off is None
                       else background_off_json(v.background_off)},
        "outline": {"pixels": v.outline_pixels, "off": v.outline_off},
        "regions": [vars(r) for r in v.regions],
        "envelope": {"strict": v.strict, "needed": v.enveloped,
                     "renders": v.renders, "freedoms": list(v.freedoms)},
        "estimated": None if v.estimated is None else {
            "tiles": v.estimated.tiles, "tile_pixels": v.estimated.side,
            "judged_pixels": v.estimated.judged, "of": v.estimated.of,
            "share_within_bound": v.estimated.bound},
        "diagnosis": [explanation_json(e) for e in v.diagnosis],
        "explained_by": None if not v.causes else v.causes[0].id,
        "terms": None if v.terms is None else split_json(v.terms),
        "notes": list(v.notes),
        "flip": None if flip is None else round(flip, 6),
    }

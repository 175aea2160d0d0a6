"""The honest ranking: which catalogue entry (or pair) explains the image under test.

A mistake is reported as the *cause* only when the image rendered with it explains the
image under test (:class:`Explanation`, :func:`diagnose`); the others are *nearest*.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable

import numpy as np

from .._progress import shares
from ..scene import Scene
from .catalogue import DESCRIPTIONS, HIGHLIGHT_FAMILY, KINDS, RASTER_MISTAKES, SPAN_BITS, recipes
from .envelope import TIES
from .judge import Suspect
from .passes import Image, Passes, Recipe
from .verdict import Explanation, Failure, TermSplit

CAUSE_SHARE = 0.95
"""A mistake that removes this share of the squared difference, leaving no failing region,
explains the image (issue 25)."""
PASSING_SHARE = 0.5
"""A mistake the image passes against is a cause only if it also removes this share (a pair,
:data:`CAUSE_SHARE`): a marginal failure may pass against an unrelated mistake's image too."""
PAIR_GAIN = 0.5
"""A pair is listed only if it removes this share of what the better of its mistakes alone
leaves."""
PAIR_REACH = 0.5
"""A pair is tried only if its two mistakes alone remove this much together: two mistakes
rarely explain more together than the sum of what each explains."""
TIES_SHARE = 0.3
"""A rasterisation mistake is tried under the other tie rules only if it removes this much."""
REMAINDER_SHARE = 0.9
"""An entry that removes this share of the judged squared difference, where no entry or
pair explains all of it, is named the cause of that part, and the rest is reported as
failing on its own (issue 34): the residual's RMS is then at most a third of the
difference's (sqrt(0.1)), so the entry's signature is most of what the eye sees; a real
renderer's lighting bug drawn by a rasteriser that also deviates lands here."""
REST_FAILING = 0.25
"""And against its image at most this share of the pixels that failed against refshade's
may still fail: the entry must move most pixels into the tolerance, not only remove most
of the squared difference (one large term put right can leave every pixel a little off)."""
NEAREST = 3
"""How many nearest entries are listed when no mistake explains the image."""
PAIR_POOL = 5
"""The best single entries tried two at a time (with every rasterisation mistake)."""


def _only_highlights_changed(terms: TermSplit) -> bool:
    changed = [g for g in terms.groups if g.changed]
    return bool(changed) and all(t.endswith("specular") for g in changed for t in g.terms)


def _levels(image: Image) -> np.ndarray:
    return np.rint(np.clip(image, 0.0, 1.0) * 255.0).astype(np.int16)


def _same_images_together(causes: list[Explanation], drawn: dict[str, np.ndarray],
                          tolerance: float) -> list[Explanation]:
    """Causes whose images in this scene lie within ``tolerance`` levels of each other at
    every pixel as one entry, the others named beside it: no image can tell them apart
    there (the verdict's own tolerance), so they are not two causes."""
    def alike(a: str, b: str) -> bool:
        return a in drawn and b in drawn and int(np.abs(drawn[a] - drawn[b]).max()) <= tolerance

    kept: list[Explanation] = []
    for e in causes:
        twin = next((i for i, k in enumerate(kept) if alike(k.id, e.id)), None)
        if twin is None:
            kept.append(e)
        else:
            kept[twin] = dataclasses.replace(kept[twin], same_image=kept[twin].same_image + (e.id,))
    return kept


def diagnose(scene: Scene, ours: Image, passes: Passes, suspect: Suspect,
             terms: TermSplit | None = None) -> list[Explanation]:
    """The causes of the image under test (``suspect``, :class:`refshade.verify.judge.Suspect`)
    differing from ``ours`` (refshade's linear render), then the nearest entries.

    Each entry's share is ``1 - sum(e(d_variant)) / sum(e(d_ours))``, ``e(d) = max(|d| - 1,
    0)^2``, in levels of 255, over the pixels the verdict judges (the object's away from
    outlines and colour jumps) with ``d`` the image's difference beyond the envelope's
    spread around each render (:meth:`refshade.verify.judge.Suspect.energy`), so that
    another rasteriser's coverage along outlines neither makes a cause nor hides one; a
    rasterisation mistake is
    judged under the best fitting of the four tie rules (its pairs under that one). An entry
    is a cause when the image passes the verdict against its variant
    (``suspect.against(variant)``, :class:`refshade.verify.judge.Suspect`: the same share,
    regions and bias, under the conformance envelope's spread), or when it removes
    :data:`CAUSE_SHARE` of the squared difference and leaves no failing region. When no
    single entry passes, pairs are tried
    (:data:`PAIR_POOL`). Returns the causes, those the image passes against first, then by
    share, or else the :data:`NEAREST` entries that remove anything, with ``cause`` false."""
    def remaining(image: Image, permuted: Callable[[Image], Image] | None = None
                  ) -> tuple[float, np.ndarray]:
        """The squared difference left against ``image`` over the judged pixels beyond the
        envelope's spread, and the difference (for the verdict against it)."""
        difference = suspect.difference(image, permuted)
        return suspect.energy(difference), difference

    total = suspect.energy(suspect.judged.difference)
    failing_before = 1.0 - suspect.judged.within
    if total == 0.0:
        return []
    found = recipes(scene, suspect.encoding)

    passing: set[str] = set()          # the causes whose image the image passes against
    drawn: dict[str, np.ndarray] = {}  # each cause's image, in 8-bit levels

    def judged(name: str, recipe: Recipe, parts: tuple[str, ...] = ()) -> Explanation:
        remains: Failure | None = None
        failing_left = None
        permuted = recipe.image if recipe.permutes else None
        image = passes.image(recipe, ours)
        left, difference = remaining(image, permuted)
        explained = 1.0 - left / total
        rasterised = not passes.sampled.exact or recipe.method is not None
        if recipe.rules is not None and recipe.rules.span_bits is not None:
            # a rasteriser's own fraction bits: SPAN_BITS, then halving the step around
            # the best (the fit is unimodal in the bits: each bit halves the steps' error)
            tried = {recipe.rules.span_bits}
            candidates = list(SPAN_BITS)
            for step in (None, 2, 1):
                if step is not None:
                    best = recipe.rules.span_bits
                    candidates = [best - step, best + step]
                for bits in candidates:
                    if bits in tried or not 0 <= bits <= SPAN_BITS[0]:
                        continue
                    tried.add(bits)
                    stepped = dataclasses.replace(
                        recipe, rules=dataclasses.replace(recipe.rules, span_bits=bits))
                    twin = passes.image(stepped, ours)
                    twin_left, twin_difference = remaining(twin, permuted)
                    if 1.0 - twin_left / total > explained:
                        image, recipe = twin, stepped
                        explained, difference = 1.0 - twin_left / total, twin_difference
            if not parts:
                found[name] = recipe
        if recipe.rules is not None and rasterised and not parts and explained >= TIES_SHARE:
            # a mistaken rasterisation has its own tie rule: the best of the four is kept
            for ties in TIES:
                tied = dataclasses.replace(recipe, rules=dataclasses.replace(recipe.rules, ties=ties))
                twin = passes.image(tied, ours)
                twin_left, twin_difference = remaining(twin, permuted)
                if 1.0 - twin_left / total > explained:
                    image, found[name] = twin, tied
                    explained, difference = 1.0 - twin_left / total, twin_difference
        cause = explained >= CAUSE_SHARE
        # two mistakes fit more images than one: a pair must also come within CAUSE_SHARE
        if explained >= (CAUSE_SHARE if parts else PASSING_SHARE):
            verdict = suspect.against(image, permuted, difference)
            if verdict.passed:
                passing.add(name)
            cause = verdict.passed or (cause and not (verdict.regions and verdict.regions[0].eroded))
            failing_left = 1.0 - verdict.within
            if not cause:
                remains = verdict.failures[0] if verdict.failures else None
        if cause:
            drawn[name] = _levels(image)
        description = (" and ".join(DESCRIPTIONS[p] for p in parts) if parts
                       else DESCRIPTIONS[name])
        if recipe.rules is not None and recipe.rules.span_bits is not None:
            description += f" ({recipe.rules.span_bits} fraction bits fit best)"
        return Explanation(name, explained, description, cause, parts, remains,
                           failing_left=failing_left)

    def by_strength(e: Explanation) -> tuple[bool, float]:
        return (e.id not in passing, -e.explained)

    singles: list[Explanation] = []
    hints = {m: r for m, r in found.items() if KINDS[m] == "hint"}
    slices = shares(3)
    with next(slices):
        mistakes = [(m, r) for m, r in found.items() if m not in hints]
        for part, (mistake, recipe) in zip(shares(max(len(mistakes), 1)), mistakes):
            with part:
                singles.append(judged(mistake, recipe))
    # a hint draws the whole scene anew: only where no mistake explains the image
    with next(slices):
        if not any(e.cause for e in singles):
            singles += [judged(m, r) for m, r in hints.items()]
    ranked = sorted(singles, key=by_strength)
    causes = [e for e in ranked if e.cause]
    lead = next((e for e in ranked if e.kind != "hint"), None)
    best_rest: tuple[str, float] = ("", 0.0)      # the entry that explains most of lead's rest
    # a single entry that only comes near (95 % of the energy) leaves room for a pair that
    # explains the image outright
    if not passing:
        with next(slices):
            share = {e.id: e.explained for e in singles}
            pool = [e.id for e in ranked if e.kind != "hint" and e.explained > 0.0][:PAIR_POOL]
            pool += [m for m in RASTER_MISTAKES if m in found and m not in pool]
            tried = list(itertools.combinations(pool, 2))
            if terms is not None and _only_highlights_changed(terms):
                family = [m for m in HIGHLIGHT_FAMILY if m in found]
                tried += [p for p in itertools.combinations(family, 2)
                          if p not in tried and p[::-1] not in tried]
            if lead is not None and lead.explained >= PASSING_SHARE:
                # the rest of an entry that explains most, diagnosed in turn: every other
                # entry on top of it (beside a large mistake a second one's own share is
                # small, so the best few alone would miss it)
                tried += [(lead.id, m) for m in found
                          if m not in hints and m != lead.id and m not in pool]
            pairs = []
            highlights = set(tried) - set(itertools.combinations(pool, 2))
            for a, b in tried:
                # colour stepped along runs depends on where the runs start, which the
                # other rasterisation entry moves: neither alone need come near
                stepped = KINDS[a] == KINDS[b] and any(
                    (rules := found[m].rules) is not None and rules.span_bits is not None
                    for m in (a, b))
                if share[a] + share[b] < PAIR_REACH and (a, b) not in highlights and not stepped:
                    continue
                both = found[a].then(found[b])
                # two rasterisation entries together are one renderer's rasteriser
                if both is not None and ({KINDS[a], KINDS[b]} & {"lighting", "shading", "model"}
                                         or KINDS[a] == KINDS[b] == "rasterisation"):
                    alone = max(share[a], share[b])
                    pair = judged(f"{a}+{b}", both, (a, b))
                    if lead is not None and lead.id in (a, b) and lead.explained < 1.0:
                        gain = (pair.explained - lead.explained) / (1.0 - lead.explained)
                        if gain > best_rest[1]:
                            best_rest = (b if a == lead.id else a, gain)
                    if pair.explained - alone >= PAIR_GAIN * (1.0 - alone):   # both add to it
                        pairs.append(pair)
            ranked = sorted(singles + pairs, key=by_strength)
            causes = [e for e in ranked if e.cause]
    if causes:
        return _same_images_together(causes, drawn, suspect.tolerance)
    if (lead is not None and lead.explained >= REMAINDER_SHARE and lead.failing_left is not None
            and lead.failing_left <= REST_FAILING * failing_before):
        # most of the difference is this entry's; what is left fails on its own account
        return [dataclasses.replace(lead, cause=True, partial=True, rest_nearest=best_rest[0],
                                    rest_explained=best_rest[1])]
    return [e for e in ranked if e.explained > 0.0][:NEAREST]

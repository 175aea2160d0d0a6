"""The check's sentences that more than one output says, each written once: the text of
``refshade check``, the HTML report, the difference sheet's title, a pytest failure, the
manifest's summary and the vertices' verdict take them from here."""

NO_CAUSE = "no known mistake explains it"
"""No entry of the catalogue, alone or paired, is the cause (the nearest may follow)."""
NOTHING_NEAR = "nothing in the catalogue comes near"
"""No entry removes any of the judged difference."""
NO_CAUSE_FOR_REST = "no known mistake explains the rest"
"""Of a cause of part of the difference: nothing explains what is left."""
DIAGNOSIS_SKIPPED = "diagnosis skipped"
"""A failing image checked without the diagnosis."""

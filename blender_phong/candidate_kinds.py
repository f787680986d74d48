"""Why a pixel has a candidate colour besides its nearest hit: the one list of kinds.

The rasteriser finds BAND, BEHIND and DEPTH (``raster.Extra.kind``), the evaluation adds TIE,
RANGE and ENVELOPE (``evaluate.Candidates.kind``); docs/verdict.md says what each one accepts.
The codes are stored as int8 in the candidates' arrays and in reports' counts by label.
"""

from __future__ import annotations

from enum import IntEnum


class CandidateKind(IntEnum):
    """A candidate's kind (int8 in arrays); ``label`` is its name in reports."""

    #: a triangle whose edge band holds the sample
    BAND = 1
    #: what a ray moved within the band reaches past every band triangle (the nearest robust
    #: hit, or the background)
    BEHIND = 2
    #: the lit/unlit variant of a hit at a float32 terminator tie
    TIE = 3
    #: a hit's colour over the float32 uncertainty of its position
    RANGE = 4
    #: an anti-aliased pixel's filter envelope
    ENVELOPE = 5
    #: a robust hit within float32 depth noise of the nearest one (surfaces crossing, touching)
    DEPTH = 6

    @property
    def label(self) -> str:
        return _LABELS[self]


_LABELS = {CandidateKind.BAND: "edge band", CandidateKind.BEHIND: "behind a silhouette",
           CandidateKind.TIE: "terminator tie", CandidateKind.RANGE: "float32 range",
           CandidateKind.ENVELOPE: "filter envelope", CandidateKind.DEPTH: "depth tie"}

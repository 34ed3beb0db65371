"""# The recombination split: a test behaviour that recombines the training behaviours' manoeuvres

Its runs' table (`SplitStudy`), under the section the ambiguity check opens.
"""

from __future__ import annotations

from lcil.experiments.recombination import RECOMBINATION
from lcil.experiments.studies.splits import SplitStudy

HEADING = "Recombination: a split the state cannot tell apart"


class Recombination(SplitStudy):
    name = "recombination"
    experiment = RECOMBINATION
    heading = HEADING


STUDY = Recombination

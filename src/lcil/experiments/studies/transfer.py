"""# The transfer split: a manoeuvre trained at one junction, asked at another

Where the test behaviour's branch is new (`new_branches_markdown`), then its runs' table
(`SplitStudy`).
"""

from __future__ import annotations

from lcil.experiments.recombination import TRANSFER, new_branches_markdown
from lcil.experiments.studies.splits import SplitStudy


class Transfer(SplitStudy):
    name = "transfer"
    experiment = TRANSFER
    heading = "Transfer: a manoeuvre trained at one junction, asked at another"

    def preamble(self) -> str:
        return new_branches_markdown(TRANSFER)


STUDY = Transfer

"""A world's splits: their names, the check that they are disjoint, and which scans validation uses.

``train`` is trained on; ``validation`` (further arrangements of training homes and further homes, generated for
validation only) is where every choice is made; ``test_arrangement`` and ``test_apartment`` are read once, at the
end. A world without validation scans (a real AVD release, or a world made before they existed) validates on its
training scans instead, and :func:`validation_of` says so, so that every run can record which it used.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from avos import AvosError

TRAIN, VALIDATION = "train", "validation"
TEST_SPLITS = ("test_arrangement", "test_apartment")
SPLIT_NAMES = (TRAIN, VALIDATION, *TEST_SPLITS)


def check_disjoint(splits: Mapping[str, Iterable[str]], where: object) -> None:
    """Refuse splits that share a scan, in one line naming ``where`` (a file), the scan and both splits."""
    seen: dict[str, str] = {}
    for split, scans in splits.items():
        for scan in scans:
            if scan in seen:
                raise AvosError(f"{where}: scan {scan} is in both the {seen[scan]} and the {split} split; "
                                "a scan belongs to one split: fix the splits (or rebuild from a world whose splits "
                                "are disjoint).")  # fmt: skip
            seen[scan] = split


@dataclass(frozen=True)
class Validation:
    """Where validation happens: the split whose scans every choice reads.

    Attributes
    ----------
    split
        ``validation`` (held-out scans), or ``train`` when the splits hold no validation scan.
    scans
        Its scans.
    """

    split: str
    scans: tuple[str, ...]

    @property
    def held_out(self) -> bool:
        return self.split == VALIDATION

    @property
    def note(self) -> str:
        """One line for the user: which scans, and why when they are the training scans."""
        if self.held_out:
            return f"validation on {len(self.scans)} held-out validation scans ({', '.join(self.scans)})"
        return (f"validation on the {len(self.scans)} training scans: the splits have no validation scans "
                "(a real AVD release, or a world made before them); choices made here cannot see transfer")  # fmt: skip

    def to_json(self) -> dict:
        return {"split": self.split, "held_out": self.held_out, "scans": list(self.scans)}

    @classmethod
    def from_json(cls, data: dict) -> Validation:
        return cls(data["split"], tuple(data["scans"]))


def validation_of(splits: Mapping[str, Mapping[str, str]]) -> Validation:
    """The one rule for which scans validation uses: the ``validation`` split's when it has any, else ``train``'s.

    Parameters
    ----------
    splits
        Split name → {scan: difficulty} (a world's ``splits.json``, a store's ``store.json`` ``splits``).
    """
    split = VALIDATION if splits.get(VALIDATION) else TRAIN
    return Validation(split, tuple(splits.get(split, {})))

"""The shared part vocabulary.

A part name means the same thing on every object ("back" is the back of any
animal, "handle" the handle of any tool), so a demo on one object names a
target that exists on another. Part ids are indices into :data:`PART_NAMES`;
id 0 means "no part" (the table, the background). Append new names at the
end only: ids are stored in assets and records.
"""

PART_NAMES: tuple[str, ...] = (
    "none",
    "body",
    "head",
    "face",
    "neck",
    "back",
    "belly",
    "torso",
    "left_arm",
    "right_arm",
    "leg",
    "tail",
    "horn",
    "ear",
    "handle",
    "hammer_head",
    "claw",
    "support",
)

PART_IDS: dict[str, int] = {name: i for i, name in enumerate(PART_NAMES)}


def part_id(name: str) -> int:
    """The id of a part name; an unknown name lists the vocabulary."""
    try:
        return PART_IDS[name]
    except KeyError:
        raise ValueError(f"unknown part {name!r}; the vocabulary is: {', '.join(PART_NAMES)}") from None

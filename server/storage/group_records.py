"""Value objects of groups (a sweep's experiments), tags, notes and archiving (migration 0006).

Frozen like :mod:`server.storage.records`; JSON-ish fields are fresh objects per call.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from server.storage.errors import InvalidArgument
from server.storage.records import JSONValue

#: A tag: letters, digits and ``_ . : / + -``, 1 to 64 characters, no spaces (a word a filter
#: can name in a URL).
TAG_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.:/+-]{0,63}")
MAX_TAGS = 32
MAX_NOTE_CHARS = 10_000
MAX_GROUP_SIZE = 10_000


def check_tag(tag: Any) -> str:
    """The tag if it matches :data:`TAG_PATTERN`, else ``InvalidArgument`` naming it."""
    if not isinstance(tag, str) or TAG_PATTERN.fullmatch(tag) is None:
        raise InvalidArgument(
            f"tag={tag!r} is not a tag: use 1 to 64 letters, digits or _ . : / + - "
            "(starting with a letter or digit), e.g. 'baseline' or 'sigma:0.1'"
        )
    return tag


@dataclass(frozen=True, slots=True)
class MemberInput:
    """One experiment to create in a group: its validated spec (a full ``model_dump``), seed,
    name and the configuration (dotted field -> value) that sets it apart in the group."""

    spec: dict[str, JSONValue]
    seed: int
    name: str
    configuration: dict[str, JSONValue]


@dataclass(frozen=True, slots=True)
class GroupMember:
    position: int
    experiment_id: str
    configuration: dict[str, JSONValue]
    seed: int


@dataclass(frozen=True, slots=True)
class GroupRecord:
    """A group of experiments submitted together, its members in grid order."""

    id: str
    name: str
    owner: str | None
    definition: dict[str, JSONValue]
    created_at: datetime
    members: tuple[GroupMember, ...]


@dataclass(frozen=True, slots=True)
class GroupPage:
    items: tuple[GroupRecord, ...]
    total: int
    limit: int
    offset: int


@dataclass(frozen=True, slots=True)
class ExperimentLabels:
    """What people put on an experiment: tags (sorted), a note, when it was archived (None:
    not archived), and the group it was submitted in (None: on its own)."""

    experiment_id: str
    tags: tuple[str, ...] = ()
    note: str | None = None
    archived_at: datetime | None = None
    group_id: str | None = None

    @property
    def archived(self) -> bool:
        return self.archived_at is not None

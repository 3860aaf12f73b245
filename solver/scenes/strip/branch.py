"""A computed strip branch with what is needed to resume it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from solver.branch import Branch


@dataclass
class StripBranch(Branch):
    """A strip branch plus what is needed to resume it: ``restart`` holds the
    continuation states w, Delta, tangents and active sets of every point and the
    scene parameters (written by :mod:`sulcus_lab.branch_io`)."""

    restart: dict[str, Any] | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    samples: dict[str, Any] | None = None
    stats: dict[str, Any] = field(default_factory=dict)

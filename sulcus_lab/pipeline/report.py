"""A Markdown report indexing a run's figures and headline numbers (leaf module)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sulcus_lab.io.atomic import atomic_file


@dataclass
class Report:
    """Sections of figures and numbers, written as ``report.md`` with relative links."""

    title: str
    root: Path
    intro: str = ""
    sections: list[tuple[str, str, list[Path], dict[str, Any]]] = field(
        default_factory=list
    )
    notes: list[str] = field(default_factory=list)

    def add(
        self,
        heading: str,
        text: str = "",
        figures: list[Path] | None = None,
        numbers: dict[str, Any] | None = None,
    ) -> None:
        """One section: a paragraph, its figures (PNG) and a table of numbers."""
        self.sections.append((heading, text, list(figures or []), dict(numbers or {})))

    def note(self, line: str) -> None:
        """A line for the closing list (skipped steps, warnings)."""
        self.notes.append(line)

    def markdown(self) -> str:
        lines = [f"# {self.title}", ""]
        if self.intro:
            lines += [self.intro, ""]
        for heading, text, figures, numbers in self.sections:
            lines += [f"## {heading}", ""]
            if text:
                lines += [text, ""]
            if numbers:
                lines += ["| quantity | value |", "| --- | --- |"]
                for k, v in numbers.items():
                    val = json.dumps(v, default=float) if not isinstance(v, str) else v
                    lines.append(f"| {k} | {val} |")
                lines.append("")
            for fig in figures:
                if fig is None or Path(fig).suffix.lower() != ".png":
                    continue
                rel = os.path.relpath(fig, self.root)
                lines += [f"![{Path(fig).stem}]({rel})", ""]
        if self.notes:
            lines += ["## Notes", ""] + [f"- {n}" for n in self.notes] + [""]
        return "\n".join(lines)

    def write(self, name: str = "report.md") -> Path:
        path = self.root / name
        with atomic_file(path) as fh:
            fh.write(self.markdown())
        return path

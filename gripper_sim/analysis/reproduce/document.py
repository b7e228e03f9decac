"""docs/REPRODUCTION.md: template blocks (templates/<name>.md) filled from the analysis.

The document is the sequence `SECTIONS`: each names a Markdown template in this
package's `templates/` directory and the function that fills its `${...}` placeholders
(`sections.py`). A new section of the reproduction is a new template file, a fill
function and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from string import Template

from ...errors import GripperSimError
from . import sections as s
from .results import Analysis

__all__ = ["Section", "SECTIONS", "template_text", "render_document"]


@dataclass(frozen=True)
class Section:
    """One block of the document: its template file and the function filling it."""

    template: str  # file name under templates/
    fill: Callable[[s.DocContext], s.Fill]


SECTIONS: tuple[Section, ...] = (
    Section("run.md", s.fill_run),
    Section("settings.md", s.fill_settings),
    Section("headlines.md", s.fill_headlines),
    Section("reference.md", s.fill_reference),
    Section("fig11.md", s.fill_fig11),
    Section("fig12.md", s.fill_fig12),
    Section("fig13.md", s.fill_fig13),
    Section("fig14.md", s.fill_fig14),
    Section("fig15.md", s.fill_fig15),
    Section("fig16.md", s.fill_fig16),
    Section("fig18.md", s.fill_fig18),
    Section("fig21.md", s.fill_fig21),
    Section("guidelines.md", s.fill_guidelines),
    Section("options.md", s.fill_options),
    Section("observations.md", s.fill_observations),
)


def template_text(name: str) -> str:
    """The text of templates/`name` (shipped with the package)."""
    return (
        resources.files("gripper_sim.analysis.reproduce")
        .joinpath("templates", name)
        .read_text(encoding="utf-8")
    )


def _render(section: Section, ctx: s.DocContext) -> str:
    try:
        return Template(template_text(section.template)).substitute(section.fill(ctx))
    except (KeyError, ValueError) as exc:  # a placeholder without a value, or a stray "$"
        raise GripperSimError(f"template {section.template}: {exc!r}") from exc


def render_document(
    a: Analysis, figures: Mapping[str, str], fig_prefix: str, figures_time: float | None = None
) -> str:
    """docs/REPRODUCTION.md: settings, run times, the headline table and every figure.

    `figures_time`: seconds spent drawing the figures after the run, if measured.
    """
    ctx = s.DocContext(a, figures, fig_prefix, figures_time)
    return "\n".join(_render(section, ctx) for section in SECTIONS)

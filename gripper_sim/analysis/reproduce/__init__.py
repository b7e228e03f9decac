"""The paper's design study (sections 5-7, Figs. 11-22): definition, runner, analysis.

`study_families(config)` defines every sweep of the study as resumable `SweepSpec`s (one
store per part under the output directory), `map_cases(config)` the single hands whose
start-by-start maps are drawn (Figs. 15, 21, 22). `run_study` runs them (locally or on a
Dask cluster), `analyse` turns the stored points into the numbers of the paper's
headline results, `write_figures` draws them and `render_document` writes the comparison
(docs/REPRODUCTION.md): every number in it is computed from the run.
Every hand keeps the span S = 400 mm of Table 2; the other lengths are set through the
normalised quantities of `gripper_sim.analysis.sweep` (L_r, E_over_S, P_over_S, R_over_S,
R_over_Rcrit), so each figure varies exactly what the paper varies.
"""

from .document import SECTIONS, Section, render_document, template_text
from .figures import FIGURES, draw_final, draw_map, write_figures
from .paper import Headline, PaperNumbers, paper_numbers
from .results import (
    Analysis,
    Crescent,
    LrOptimum,
    OmegaCurve,
    Profile,
    RadiusRange,
    Trend,
    adjacent_pairs,
    analyse,
    crescent,
    critical_omega,
    monotone_steps,
    profile,
    radius_range,
    summary_json,
    trend,
)
from .rows_size import headline_rows
from .runner import MapStore, StudyRun, run_study
from .study import (
    FULL,
    QUICK,
    RUNS_FILE,
    Family,
    MapCase,
    Part,
    StudyConfig,
    conventional_base,
    map_cases,
    new_design_base,
    study_families,
    t_max_for,
)
from .text import HEADLINES, Row

__all__ = [
    "StudyConfig",
    "FULL",
    "QUICK",
    "Part",
    "Family",
    "MapCase",
    "conventional_base",
    "new_design_base",
    "t_max_for",
    "study_families",
    "map_cases",
    "MapStore",
    "StudyRun",
    "run_study",
    "Profile",
    "profile",
    "adjacent_pairs",
    "Trend",
    "trend",
    "monotone_steps",
    "critical_omega",
    "Crescent",
    "crescent",
    "RadiusRange",
    "radius_range",
    "OmegaCurve",
    "LrOptimum",
    "Analysis",
    "analyse",
    "summary_json",
    "FIGURES",
    "draw_map",
    "draw_final",
    "write_figures",
    "HEADLINES",
    "Row",
    "headline_rows",
    "render_document",
    "Section",
    "SECTIONS",
    "template_text",
    "Headline",
    "PaperNumbers",
    "paper_numbers",
    "RUNS_FILE",
]

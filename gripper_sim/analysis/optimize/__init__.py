"""Inputs that maximise the SGR, and design guidelines computed from the evaluated points.

Method: a coarse-to-fine lattice search on the grid engine.

SGR on a finite grid of starts is piecewise constant in every input (it counts grid
cells), so its gradient is zero almost everywhere and it has wide plateaus and small
steps. Gradient methods and Nelder-Mead stall on such plateaus; golden-section search
assumes a unimodal function, which a step function with grid noise is not; an
evolutionary search (differential evolution) copes but needs hundreds of evaluations
for one or two inputs. A lattice is deterministic, reuses every stored evaluation, sends
whole batches to a Dask cluster at once, and its evenly spread exploration points double
as the data of the design guidelines. The search runs in two stages:

1. Explore: an evenly spaced lattice of `explore` points per input (21 for one input, 9
   for two, 5 for three, else 4) over the box, at a coarse grid step (`coarse_step`, or
   `coarse_factor` x the requested step but not coarser than 0.05 S nor finer than the
   requested step) - cheap, and enough to locate the peak region.
2. Refine, at the requested grid step: from each of the best `seeds` exploration points,
   a pattern search that halves its spacing each level: the centre and its neighbours at
   +-h along every input (all 3^D - 1 neighbours for D <= 2 inputs, the 2D compass
   neighbours otherwise, clipped to the box) are evaluated, the best becomes the centre
   (a tie keeps the current centre), until h <= xtol x range on every input.

The optimum is the best evaluation at the requested step; among equal SGRs (a plateau)
the one nearest their centroid. Guidelines: the optimum (for L_r also as the link ratio
L_L:L_U), its position in the range, and trends of SGR (and mean grasp time) with each
input stated only where a two-sided sign test on adjacent exploration points along that
input is significant (p < alpha), with the counts and p-value. A trend over the whole
range is stated only when the optimum lies at an end of it; for an optimum inside the
range the two sides are tested separately; those tests are descriptive (the split point
is the maximum found, which favours a rise below it and a fall above it), and every
statement carries its counts.
"""

from .guidelines import design_guidelines
from .outputs import plot_evaluations, write_outputs
from .search import OptimizeStart, optimize, refinement_bound
from .settings import (
    Bound,
    Evaluation,
    Guideline,
    OptimizeResult,
    OptimizeSettings,
    neighbour_steps,
    parse_bound,
    sign_test,
    step_counts,
)

__all__ = [
    "Bound",
    "parse_bound",
    "OptimizeSettings",
    "Evaluation",
    "Guideline",
    "OptimizeResult",
    "sign_test",
    "step_counts",
    "neighbour_steps",
    "optimize",
    "OptimizeStart",
    "refinement_bound",
    "design_guidelines",
    "plot_evaluations",
    "write_outputs",
]

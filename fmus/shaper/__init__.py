"""Input-shaper math for the smsi shaper FMU: design (shapers), analysis, digitising for a sampled
controller, applying a shaper to commands (signals) and reports.  numpy/scipy only, relative imports
only, so the package can be copied into an FMU's resources under another name."""
from .shapers import (ShaperError, Shaper, SHAPERS, known_types, design, convolve, from_impulses,
                      parse_impulses)
from .analysis import residual_vibration, insensitivity, rounding_cost
from .digitise import digitise, digitise_design
from .signals import step_levels, shaped_step, shaped_ramp, shape_sampled
from .report import shaper_report, format_table

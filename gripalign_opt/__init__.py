"""gripalign_opt: self-aligning gripper jaws (Zhang & Goldberg 2002), optimised for robustness.

Four point tips on a parallel-jaw gripper topple a part into a desired orientation as the
jaws close, then hold it in form closure.  This package computes where the tips go and
judges every design with one exact certificate (:func:`certify`).
Units at every interface: millimetres and degrees.
"""

from .certificate import (Certificate, Condition, OffsetOutcome, certify, certify_many,
                          offset_response, offset_window)
from .design import Contact, Design, example_design, example_designs, load_design
from .compare import Comparison, CompareRow, compare
from .errors import GripAlignError
from .optimize import OptimizeResult, OptimizeStats, optimize_design
from .problem import Friction, Problem, embedded_parts, load_problem
from .sampler import SampleResult, SamplerStats, sample_designs
from .tradeoffs import AlignabilityMap, ParetoFront, alignability_map, pareto_front
from . import plots  # figures; matplotlib is imported only when one is drawn
from .export import export_jaws
from .sim import SimResult, simulate

__all__ = [
    "AlignabilityMap",
    "Certificate",
    "CompareRow",
    "Comparison",
    "Condition",
    "Contact",
    "Design",
    "Friction",
    "GripAlignError",
    "OffsetOutcome",
    "OptimizeResult",
    "OptimizeStats",
    "ParetoFront",
    "Problem",
    "SampleResult",
    "SamplerStats",
    "SimResult",
    "alignability_map",
    "certify",
    "certify_many",
    "compare",
    "embedded_parts",
    "export_jaws",
    "example_design",
    "example_designs",
    "load_design",
    "load_problem",
    "offset_response",
    "offset_window",
    "optimize_design",
    "pareto_front",
    "plots",
    "sample_designs",
    "simulate",
]

__version__ = "0.1.0"

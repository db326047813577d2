"""gripalign_opt: self-aligning gripper jaws (Zhang & Goldberg 2002), optimised for robustness.

Four point tips on a parallel-jaw gripper topple a part into a desired orientation as the
jaws close, then hold it in form closure.  This package computes where the tips go and
judges every design with one exact certificate (:func:`certify`).
Units at every interface: millimetres and degrees.
"""

from .certificate import (Certificate, Condition, OffsetOutcome, certify, certify_many,
                          offset_response, offset_window)
from .design import Contact, Design, example_design, example_designs, load_design
from .errors import GripAlignError
from .problem import Friction, Problem, embedded_parts, load_problem
from .sampler import SampleResult, SamplerStats, sample_designs
from .sim import SimResult, simulate

__all__ = [
    "Certificate",
    "Condition",
    "Contact",
    "Design",
    "Friction",
    "GripAlignError",
    "OffsetOutcome",
    "Problem",
    "SampleResult",
    "SamplerStats",
    "SimResult",
    "certify",
    "certify_many",
    "embedded_parts",
    "example_design",
    "example_designs",
    "load_design",
    "load_problem",
    "offset_response",
    "offset_window",
    "sample_designs",
    "simulate",
]

__version__ = "0.1.0"

"""Design sweeps: a question (certify, region, envelope) at every point of a product of
scenario axes, on Dask distributed (an embedded local cluster or an existing one).

The SPEC is parsed and checked once (:mod:`viscert.sweep.spec`), each point is a task
(:mod:`viscert.sweep.runner`), and the rows form a deterministic CSV table
(:mod:`viscert.sweep.table`) drawn as an atlas (:mod:`viscert.sweep.atlas`).
"""

from viscert.sweep.runner import SweepResult, answer_point, run_sweep
from viscert.sweep.spec import Point, SweepSpec, parse_spec, read_spec

__all__ = [
    "Point",
    "SweepResult",
    "SweepSpec",
    "answer_point",
    "parse_spec",
    "read_spec",
    "run_sweep",
]

"""Scoring a monitoring pipeline against the simulator's ground truth (no ROS import).

truth      ground truth of a bag: fault episodes with onset and severity over time (read_truth)
mapping    how to read a pipeline's /diagnostics statuses (load_mapping, REFERENCE_MAPPING)
verdicts   the pipeline's state per point and fault kind over time (read_verdicts)
reference  the reference monitor's core over a truth bag, baseline from a separate healthy run
scoring    detections (delay, severity at detection) and false alarms per hour (score, format_table)
"""
from loco_vib.score.mapping import REFERENCE_MAPPING, MappingError, PipelineMapping, load_mapping  # noqa: F401
from loco_vib.score.scoring import format_table, score  # noqa: F401
from loco_vib.score.truth import Truth, TruthError, read_truth  # noqa: F401
from loco_vib.score.verdicts import VerdictError, Verdicts, read_verdicts  # noqa: F401

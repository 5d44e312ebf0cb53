"""Gait analysis of pose sequences: events, cycles, spatiotemporal parameters, clinical angle curves.

One module per job: :mod:`.smoothing` (Kalman + RTS smoother), :mod:`.events` (Zeni heel strike /
toe off), :mod:`.angles` (knee and hip flexion, event signals), :mod:`.parameters` (cycles and
parameters), :mod:`.gait` (the analysis of one sequence and its ``gait.json``), :mod:`.figures`
and :mod:`.report` (the output files), :mod:`.files` (the file edge), :mod:`.mocap_events` and
:mod:`.validate` (reference events from 3D mocap and the comparison). See ``docs/gait_analysis.md``.
"""

from .files import analyse_track
from .gait import GaitAnalysis, analyse_poses, to_json

__all__ = ["analyse_track", "analyse_poses", "to_json", "GaitAnalysis"]

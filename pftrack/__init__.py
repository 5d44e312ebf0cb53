"""pftrack: 2D pose tracking of walking people in side-view video.

Implements *Learning local models for 2D human motion tracking* (Wang, Deng,
Qiu, Xia, Wang): a motion database of side-view walking poses and rendered
silhouettes, local Gaussian priors and local AR(2) dynamics learnt per frame,
and a MAP pose search against a deformable 2D body model.
"""

__version__ = "0.1.0"

"""loco_vib: finite-element vibration simulator of a locomotive transmission, with ROS 2 nodes.

The numerics core (``config``, ``model``, ``analysis``, ``sim``, ``monitor``) imports no ROS module;
``ros`` is the only sub-package that does, ``bag`` speaks MCAP and CDR.
"""

__version__ = '0.1.0'

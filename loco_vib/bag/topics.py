"""Topic names of loco_vib streams in a bag, relative to the simulator's namespace.

``<ns>/loco_vib/accel/<point>`` (PointCloud2) and ``<ns>/loco_vib/shaft_speeds`` (JointState): a topic
is recognised by these marks whatever namespace prefix it was recorded under.
"""
ACCEL_MARK = 'loco_vib/accel/'
SPEED_SUFFIX = 'loco_vib/shaft_speeds'

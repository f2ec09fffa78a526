"""Sorting: the UR5 sorts boxes and cylinders by colour into three walled bins."""

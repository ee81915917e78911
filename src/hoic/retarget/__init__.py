"""Bring your own tracker: keypoint layouts, inverse kinematics onto hoic's hand, object-pose
conventions, and the import of tracker output into (and the export of refined motion out of)
``hoic.sequence/1``."""

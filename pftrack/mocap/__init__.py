"""Motion capture readers (Acclaim ASF/AMC, BVH), 3D kinematics and the BVH exporter."""

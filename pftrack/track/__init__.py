"""The MAP trackers of Sec. 2.4: the objective, the two search methods and the frame loop."""

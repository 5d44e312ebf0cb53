"""The volumetric silhouette renderer (not the tracker's 2D body model) and its body shapes."""

"""Input readers at the edge: frame folders (binary silhouette masks) in natural sort order."""

from .frames import (IMAGE_SUFFIXES, FrameFolder, list_frame_files, natural_key, open_frame_folder,
                     read_mask)

__all__ = ["IMAGE_SUFFIXES", "FrameFolder", "list_frame_files", "natural_key", "open_frame_folder",
           "read_mask"]

"""Per-frame local models of the paper (Sec. 2.2): local region retrieval, static prior, AR(2) dynamics."""

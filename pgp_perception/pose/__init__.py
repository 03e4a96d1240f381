"""Per-class PointNet pose estimators: orientation as a classification over fixed rotation
bins, position as a Gaussian regression; sampling them gives p(q | c, o)."""

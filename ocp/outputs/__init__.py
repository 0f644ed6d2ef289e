"""What a person reads: CSV tables, figures, the 3D view, the results page, URDF, the C export."""

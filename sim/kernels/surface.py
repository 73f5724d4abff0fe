"""The one constant every collider shares."""
SURFACE_OFFSET = 1e-4  # a plane (or a mesh's triangle) pushes a crossing mass this far back to the side it came from

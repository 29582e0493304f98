"""The rerun viewer: ``viewer`` (episodes -> recordings), ``scene`` (3-D geometry), ``names`` (plot labels)."""

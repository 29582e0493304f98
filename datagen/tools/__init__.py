"""Tools over a finished store: verify, render, export, video (each imports the pipeline, never the CLI)."""

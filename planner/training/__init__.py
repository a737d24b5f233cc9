"""Training pipeline of the embedded contour CLIP scorer: icons -> silhouettes -> formations -> open_clip."""

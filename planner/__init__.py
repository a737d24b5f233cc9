"""Planner: words to CLIP-scored formations (the CLIPSwarm paper) and formations to shows."""

"""Scenes: loaders, the procedural generator, flight volumes and GT samples."""

"""Monte Carlo studies on Dask: a study file's cases x payloads x seeds as batch-mode chunks.

Dask, distributed and pyarrow (the `study` extra) are imported only by the engine and the tables.
"""

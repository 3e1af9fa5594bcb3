"""Many bags: `evarobot analyze` and `evarobot estimate` over many bags as Dask tasks, one row per bag
(Parquet and Markdown); and the re-estimation of one bag that `evarobot estimate` runs for each.

Dask, distributed and pyarrow (the `study` extra) are imported only by `table.py`.
"""

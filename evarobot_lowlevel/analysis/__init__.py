"""Analysis of bags: metrics (metrics.json), time series and figures, apart from bag storage."""

"""The robust estimator (docs/estimator.md): block-summed instrumental variables with a change test.

Modules, each imported by its own name: `layout` (the state's index constants and `describe`),
`sums` (solvers of the block sums), `gmm` (carried information after a change), `estimator` (the
per-sample update and the output), `change` (alarm, candidate, decision), `drift` (the drift check),
`window` (the drift alarm's window), `relocate` (the change time).
"""

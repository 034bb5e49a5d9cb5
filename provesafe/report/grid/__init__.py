"""``provesafe report --grid``: one report folder per parameter set, and an index over the sets.

``plan`` checks the grid and every output folder before any work; ``run`` runs the sets (in this process, on
local processes or a Dask cluster) and keeps each finished one; ``index`` builds the index table (one row per
set, one column per obligation group, one per physical property); ``boundary`` reads the symbolic verdicts
(``prove --symbolic``) as data; ``figures`` draws the maps over the varied parameters.
"""

"""Campaigns: many independent offline cases (flights, gust loads, flutter points) from one spec.

``aeroelastic-ros campaign SPEC.yaml`` (docs/campaigns.md): :mod:`.spec` reads and checks the
file, :mod:`.cases` expands it into cases with a content hash and seed each, :mod:`.runners`
computes one case, :mod:`.executors` hands them to a ``concurrent.futures`` executor (a process
pool, or Dask), :mod:`.table` keeps the journal, the results table and the summary, :mod:`.plots`
draws them, :mod:`.run` ties it together.
"""

"""Campaigns: one base scenario flown many times with some of its fields changed, on Dask.

  spec    the campaign file (grid, Monte Carlo dispersions, worst-case search) read and checked, with its limits
  tables  its tables read alone: [grid] axes, [dispersions], [search] (objectives, margins), [pytest]
  cases   the Campaign it becomes and its cases (a Case: one run), made as the engine asks
  task    one case flown: a small Case in, a small row record out (runs on a worker)
  engine  the Dask client: a LocalCluster, or a scheduler at an address the user gives
  store   the row table (Parquet parts, consolidated into rows.parquet)
  search  the worst-case search (differential evolution, then local refinement)
  runner  a campaign run into its folder, resumable; a row rebuilt as a scenario
  bench   runs per hour and the per-run costs
The command line is harness.cli.campaign.
"""

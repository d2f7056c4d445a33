"""Campaigns: thousands of flights of the scenarios, drawn and swept, flown on Dask, stored in Parquet.

    quadpath campaign CAMPAIGN.toml --out DIR [--workers N] [--scheduler ADDRESS]

A campaign file (schema; everything under ``[campaign]``)::

    [campaign]
    name = "..."                     # default: the file stem;  description = "..." optional
    base = ["circle", "my.toml"]     # built-in scenario names (scenarios/) or scenario files,
                                     # taken in turn: draw i flies base i mod len(base)
    flights = 200                    # number of draws
    seed = 2026                      # draw i uses numpy.random.default_rng([seed, i])
    engine = "c"                     # optional: sets simulation.engine of every flight
    [campaign.draw]                  # dotted scenario keys, or bare variable names for [campaign.set]
    "disturbances.mass_mismatch" = {uniform = [-0.2, 0.2]}
    "controller.k" = {normal = [30, 3]}
    "vehicle.preset" = {choice = ["crazyflie", "one_kg"]}
    "disturbances.seed" = {integers = [0, 2147483646]}       # inclusive bounds
    r = {uniform = [0.0, 0.5]}                               # a variable
    [campaign.grid]                  # a full sweep, crossed with the draws (flights x points)
    "reference.speed" = [0.5, 1.0, 1.5]
    [campaign.set]                   # fixed values, or {expr = "..."} of the variables and
    "initial.offset_e1" = {expr = "r"}                       # model_mass (kg, base vehicle model)
    "disturbances.wind" = [{type = "constant", velocity = [1, 0, 0], drag = {expr = "0.34 * model_mass"}}]
    [campaign.thresholds.wide]       # optional extra success criteria -> column wide_met
    dist_max = 0.05
    speed_error_max = 0.05
    yaw_error_max_deg = 2.0

Every flight's scenario (the base with its drawn, grid and set values) is validated like a
scenario file before any flight flies; a bad value fails the campaign with one line naming the
campaign key (``quadpath campaign`` exits 2). Flights are seeded by index, so the rows do not
depend on the number of workers or the order in which flights finish. Rows stream into
``DIR/flights.parquet`` (:mod:`quadpath.campaign.store`); rerunning the same command resumes, flying
only the flights not stored yet; ``DIR/report.md`` (:mod:`quadpath.campaign.report`) has the plots.

Where the flights run (:func:`quadpath.campaign.execute.dask_client`):

- default: a ``dask.distributed.LocalCluster`` on this machine, ``--workers N`` processes with one
  thread each (no set-up);
- a cluster: start a scheduler on one machine and workers on the others (every machine with
  quadpath and the ``campaign`` extra installed, same versions), then pass its address::

      dask scheduler --port 8786                                    # machine A
      dask worker tcp://A:8786 --nworkers 8 --nthreads 1            # each worker machine
      quadpath campaign CAMPAIGN.toml --out DIR --scheduler tcp://A:8786

  Base scenario files travel with the tasks (workers need no copy of them).
- batch systems and Kubernetes: start the scheduler and workers with ``dask-jobqueue`` (e.g.
  ``SLURMCluster(cores=1, processes=1, memory="2GB").scale(jobs=64)``, then its
  ``scheduler_address``) or the Dask Kubernetes operator / Helm chart, and pass the address the
  same way.
"""

from quadpath.campaign.execute import run_campaign
from quadpath.campaign.report import write_report
from quadpath.campaign.spec import Campaign, CampaignError, load_campaign, parse_campaign

__all__ = ["Campaign", "CampaignError", "load_campaign", "parse_campaign", "run_campaign", "write_report"]

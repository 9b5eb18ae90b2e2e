"""Sweep launcher: methods × tasks × seeds as submitit jobs, one run directory in the results schema per job.

``python -m results.sweep --methods sold,random --tasks all --seeds 0,1,2 --env-steps N --out ROOT
[--tier paper|small|smoke] [--gpus-per-job G] [--extra METHOD=ARGS ...]`` runs every (method, env, seed) whose run
directory ``run_dir_for(ROOT, method, env, seed)`` is not finished yet, through submitit's local executor (at most
``--parallel`` at once on this machine) or SLURM (``--cluster slurm``). Each job runs the method's own command in a
subprocess; its output goes to ``ROOT/_sweep/<job>/command.log``.

Budgets (``--env-steps``) are simulator steps and must be a whole number of agent steps (a multiple of the action
repeat, 2 on the suite's envs); each method gets them in its own unit, so the final evaluation falls at the same
simulator step, and gets the same index (``sold_envs.protocol.eval_index``), in every method. Devices follow the
job's GPU (``--gpus-per-job``; locally, the GPUs this machine shows when it is not given): SOLD and w/o OCE get
``--device cuda|cpu``, DreamerV3 ``fabric.accelerator=cuda|cpu``; TD-MPC2 needs a GPU and is refused without one.
``--tier`` is one scale tier for every trained method (default ``paper``: each method's paper configuration), which
each method maps to its own configuration (``commands.TIER_ARGS``: SOLD's and w/o OCE's ``--preset``, ``debug`` for
smoke; DreamerV3's ``--preset``; TD-MPC2's ``--preset`` with its ``model_size``). The old per-method ``--preset``
and ``--dreamer-preset`` are refused.
``--extra METHOD=ARGS`` (repeatable) appends arguments to that method's commands only.

Run states: *finished* (``read_run`` validates it and ``run.json`` has ``end_time``) is skipped; *unfinished* (the
directory exists with files but no ``end_time``) is resumed where the method can (sold, sold-wo-oce: ``--resume``
from ``checkpoints/latest.pt``, to a budget no smaller than the one ``run.json`` records; the bounds simply replay)
and otherwise left alone unless ``--restart-unfinished``, which first moves it to
``ROOT/_sweep/<job>/unfinished-<time>/`` (its ``run.json`` renamed ``run.json.unfinished``); *new* runs are started.
A resume keeps the run's tier: the preset ``run.json`` records is read as its tier
(``results.collect.TIER_OF_PRESET``: SOLD's ``debug`` is smoke, the legacy ``12m`` and ``model_size=5`` are paper).
A finished run whose budget, tier or episode count differs from the sweep's is a *conflict*: never touched, reported.

A lock file ``ROOT/_sweep/<job>/job.json`` marks a job while it runs, so a second sweep over the same root does not
start it again. The sweep process submits and waits: locally at most ``--parallel`` jobs at once (submitit's local
executor itself starts every submitted job at once), on SLURM all at once unless ``--parallel`` is given.

Exit status: 1 if a job failed, else 2 if runs were left alone (unfinished, running elsewhere, in conflict), else 0.

Modules: ``cli`` (the command line), ``commands`` (the methods, their devices, budgets and commands), ``status``
(run states, resume checks, locks, the ``_sweep`` folder), ``plan`` (the job table), ``job`` (what runs inside a
submitit job) and ``executor`` (submitting the jobs and waiting for them).
"""

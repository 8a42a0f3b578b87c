"""Seeds and hyperparameter sweeps on Optuna: one command, any number of workers.

One module per job: :mod:`~agents.learning.sweep.config` (the command's settings),
:mod:`~agents.learning.sweep.storage` (where the study lives, and the workers' heartbeats),
:mod:`~agents.learning.sweep.study` (planning the trials and claiming them),
:mod:`~agents.learning.sweep.space` (the search spaces), :mod:`~agents.learning.sweep.objective`
(the validation episodes and score), :mod:`~agents.learning.sweep.pruning`,
:mod:`~agents.learning.sweep.worker` (a worker's loop: check, join, claim, train, tell),
:mod:`~agents.learning.sweep.report` and the command line (``__main__``).

    python -m agents.learning.sweep --algo ppo --study ppo-seeds --seeds 0 1 2 3 4 --report
    python -m agents.learning.sweep --algo ppo --study ppo-search --search --n-trials 40 -n 200000
    python -m agents.learning.sweep ... --storage postgresql://user:pass@host/db   # the same on N machines

Every worker runs the same command and joins the same study. The study's trials are planned once,
by the worker that creates the study (the creation is atomic in every storage): one trial per seed
without ``--search``, ``--n-trials`` trials with it, all enqueued as ``WAITING``. Each worker then
takes the next waiting trial (a compare-and-set in the storage: a trial goes to one worker only)
until none is left, so that N workers run exactly the planned trials between them and stop
together. Optuna's ``study.optimize`` is not used: when the queue runs dry it creates a new trial,
and its ``MaxTrialsCallback`` is checked only after a trial, so two workers that finish at the
same moment can both start one more. A trial that fails (an error, a worker killed) is marked
``FAIL``; running the command again plans a new trial in its place (the same seed without
``--search``). On SQLite and database URLs, a worker's heartbeat lets the others fail the trial
of a worker that died outright (SIGKILL, a lost machine) after :data:`GRACE_PERIOD_S` and queue
it again; a journal file has no heartbeat, and such a trial stays ``RUNNING`` there until it is
told otherwise (``study.tell(number, state=TrialState.FAIL)``). A trial taken while an equivalent one
already runs or ran (two restarted workers that both re-planned a failed trial) ends as ``FAIL``
with the user attribute ``skipped`` and trains nothing.

Storage (``--storage``): a path ending ``.db`` is a SQLite file, ``.log`` or ``.jsonl`` an Optuna
journal file (``JournalFileBackend``: no database server, safe on one machine or a shared file
system with locks), anything with ``://`` a database URL passed to Optuna as it is
(``postgresql://user:pass@host/db`` with ``psycopg2`` or ``psycopg`` installed, ``mysql://...``).
The default is ``<log folder>/<study>.db``.

Without ``--search``, each seed of ``--seeds`` is one trial with the given hyperparameters (no
pruning: every seed runs its whole budget, or the statistics over seeds would be biased), and
``--report`` evaluates the completed runs on the suite as one group over seeds
(:func:`agents.evaluation.evaluate.evaluate_paths`: mean, IQM and 95 % bootstrap intervals). With
``--search``, each trial samples hyperparameters from :data:`SEARCH_SPACES` (after rl_zoo3's
``hyperparams_opt.py``; the keys ``--hyperparams`` gives stay fixed) and trains on the first
seed of ``--seeds``; evaluations during training
are reported to the trial and the pruner (``--pruner``) may stop it there.

The objective (minimised) is the mean peak ``max|R|`` over ``--val-episodes`` validation episodes
drawn from the training distribution (the run's own env arguments, no fixed manoeuvre) with the
seeds ``VALIDATION_SEED_BASE + k``: never the evaluation suite's seeds (10 000 and up) and never
those of the training envs or of the evaluation during training (checked). Tuning on the suite
would leak the test into the choice of hyperparameters, and the suite's numbers would no longer
say how a policy does on cases it was not chosen on. The model scored is the run's
``best_model.zip``, what ``agents.evaluation`` loads from a run folder.

Each trial's user attributes hold its seed, its run folder (on the machine of its ``worker``,
``host:pid``) and its objective; the run folder holds ``sweep_trial.json`` (study, trial, state,
hyperparameters). Run folders go to ``<log folder>/<study>/<algo>/<env>_<n>``.
"""

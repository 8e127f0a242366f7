"""What a sweep's folder holds: its files and folders, its kind, and the first columns of its runs table
(written by :mod:`maresim.campaign.sweep`, read by :mod:`maresim.campaign.summary`; docs/campaigns.md)."""

from __future__ import annotations

#: Columns every row has, before the dispersed values and the metrics; the last two are derived
#: from the whole row and the mission's requirements when the parts are merged.
BASE_COLUMNS = ("index", "seed", "status", "reason")
JUDGED_COLUMNS = ("passed", "failed_requirements")
#: The runs table, the plan record, and the summary with its statistics and pass rate.
RUNS_FILE, PLAN_FILE, SUMMARY_FILE = "runs.parquet", "sweep.plan.json", "sweep.json"
#: A copy of the dispersion file the sweep flies, beside the base mission as flown.
DISPERSION_COPY = "dispersion.toml"
#: The kind of folder a sweep writes (OutputFolder.claim): a run's folder is refused.
FOLDER_KIND = "sweep"
#: The Parquet parts of an unfinished sweep, and the thinned paths of the runs that keep theirs.
PARTS_FOLDER, PATHS_FOLDER = "runs.parts", "paths"

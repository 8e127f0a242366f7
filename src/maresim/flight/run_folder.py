"""What a run's folder holds besides its figures and the files of its provenance: the names of the log, the
CSV copy and summary.json, summary.json's keys of the log's record and of a sweep run's dispersed values,
and the folder's kind (written by :mod:`maresim.flight.mission_run`, read by :mod:`maresim.flight.log_parts`,
the API and the sweep)."""

from __future__ import annotations

#: The files a run writes besides its figures; summary.json is written last.
LOG_NAME, CSV_NAME, SUMMARY_NAME = "log.parquet", "log.csv", "summary.json"
#: The LBL ranges of a run that has them (maresim.flight.ranges), one row per interrogation.
RANGES_NAME = "ranges.csv"
#: The USBL fixes of a run that has them (maresim.flight.usbl_fixes), one row per interrogation.
USBL_FIXES_NAME = "usbl_fixes.csv"
#: summary.json's record of the log (its run's id, rows and parts: maresim.flight.log_parts), and of the
#: values a sweep's dispersion drew for the run (maresim run --sweep-run).
LOG_RECORD_KEY, DISPERSED_KEY = "log", "dispersed"
#: The kind of folder a run writes (OutputFolder.claim): a sweep's folder is refused.
FOLDER_KIND = "run"

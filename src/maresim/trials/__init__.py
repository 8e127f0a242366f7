"""Sea trials: a vehicle's own logs read as maresim's channels (issue 21, section 1; docs/trials.md).

``maresim.trials.read(path, columns=None)`` reads maresim's run folders and logs, any CSV or Parquet file
(named as maresim's log, or through a column map: :mod:`.column_map`) and LSTS IMC logs (:mod:`.imc`), and
returns a :class:`Trial`. ``maresim.trials.compare(trials, vehicle)`` replays trials through a vehicle and
gives how well each channel fits (:mod:`.comparison`, on the multiple-shooting replay of :mod:`.replay`);
``maresim.trials.identify(trials, vehicle, free)`` identifies the free coefficients with their uncertainty and
what the trials cannot determine (:mod:`.identification`). :func:`design_trials` (:mod:`.design`) writes the
manoeuvre missions worth flying to identify a vehicle.
"""

from __future__ import annotations

from .column_map import ColumnMap, load_column_map
from .comparison import Comparison, compare
from .design import TrialDesign, design_trials
from .identification import Identification, identify
from .reading import read
from .trial import Trial, TrialSource

__all__ = ["ColumnMap", "Trial", "TrialDesign", "TrialSource", "design_trials", "load_column_map", "read",
           "Comparison", "compare", "Identification", "identify"]

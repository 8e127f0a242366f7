"""The coverage of identify's 95 % intervals over noise seeds, for the report and docs/trials.md (a script, not a
test: it takes minutes). Each seed flies the designed trials anew against the plant (tests/trial_factory.py:
sensor noise at a real vehicle's rates, the controllers flying on the noisy sensors) and identifies the free
coefficients from them; a coefficient counts only in the seeds where identify did not flag it.

    PYTHONPATH=src:tests python tests/identify_coverage.py --seeds 50 --designs surge_steps --duration-scale 0.5 \\
        --free X_u,X_uu,X_udot --plant X_u=1.3,X_uu=0.7,X_udot=1.4
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from maresim.trials import identify
from trial_factory import coefficient, synthetic_flights, true_plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--designs", default="surge_steps")
    parser.add_argument("--duration-scale", type=float, default=0.5)
    parser.add_argument("--free", default="X_u,X_uu,X_udot")
    parser.add_argument("--plant", default="X_u=1.3,X_uu=0.7,X_udot=1.4")
    arguments = parser.parse_args()
    names = arguments.free.split(",")
    plant = {key: float(value) for key, value in (item.split("=") for item in arguments.plant.split(","))}
    truth = np.array([coefficient(true_plant(plant), name) for name in names])
    held, counted, flagged = np.zeros(len(names)), np.zeros(len(names)), np.zeros(len(names))
    wall, cpu = time.perf_counter(), time.process_time()
    for seed in range(arguments.seeds):
        flights = synthetic_flights(arguments.designs.split(","), plant_scale=plant, seed=1000 + seed,
                                    duration_scale=arguments.duration_scale)
        frame = identify([flight.trial for flight in flights], "mares", names).parameters
        determined = ~frame["flagged"].to_numpy()
        inside = (frame["ci95_low"].to_numpy() <= truth) & (truth <= frame["ci95_high"].to_numpy())
        held += inside & determined
        counted += determined
        flagged += ~determined
        print(f"seed {seed}: " + ", ".join(f"{name} {value:.4g} [{low:.4g}, {high:.4g}]{' F' if flag else ''}"
                                           for name, value, low, high, flag in zip(
                                               names, frame["estimate"], frame["ci95_low"], frame["ci95_high"],
                                               frame["flagged"])), flush=True)
    for k, name in enumerate(names):
        print(f"{name}: true {truth[k]:.4g}; interval holds it in {held[k]:.0f} of {counted[k]:.0f} seeds where "
              f"determined ({held[k] / max(counted[k], 1):.0%}); flagged in {flagged[k]:.0f}")
    print(f"{arguments.seeds} seeds in {time.perf_counter() - wall:.0f} s wall, {time.process_time() - cpu:.0f} s CPU")


if __name__ == "__main__":
    main()

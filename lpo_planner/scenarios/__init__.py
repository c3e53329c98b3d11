"""Scenarios: their files (``spec``, ``catalog``), definitions, random scenes and problem sets.

``SCENARIO_NAMES`` lists the scenario files found at import (``catalog.scenario_dirs``) by seed
stream; it is free of heavy imports, so the command line can offer the names without loading
Pinocchio or torch.
"""

from lpo_planner.scenarios.catalog import scenario_names

SCENARIO_NAMES = scenario_names()
"""Every scenario, by seed stream (the paper's three first: ``config/scenarios``)."""

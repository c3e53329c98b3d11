"""Build any registered planner for a stored benchmark problem, loading models when it needs them."""

from __future__ import annotations

from pathlib import Path

from ..networks.bundle import load_models
from ..scenarios import Scenario
from ..scene import Problem
from .base import Planner, make_planner

LEARNED_PLANNERS = {"latent_sampling": ("cvae",), "lcbirrt": ("cvae", "validity"),
                    "lcbirrt_lpo": ("cvae", "validity", "distance")}
"""Planners that need trained networks, with the networks each needs."""
DEFAULT_MODELS_ROOT = Path(__file__).resolve().parents[2] / "models"
"""The shipped models (``models/<scenario>/`` at the repository root)."""


def planner_for_problem(name: str, scenario: Scenario, problem: Problem, models_root: Path | None = None,
                        **options) -> Planner:
    """``make_planner`` for ``problem``'s scene; learned planners get ``models_root/<scenario>``
    (default: the shipped models) and the scene's occupancy grid and SDF. Raises ValueError
    (ModelError) naming a missing or mismatched model file."""
    if name not in LEARNED_PLANNERS:
        return make_planner(name, scenario, problem.scene.boxes, **options)
    models = load_models(Path(models_root or DEFAULT_MODELS_ROOT) / scenario.name, scenario, LEARNED_PLANNERS[name])
    extra = {} if name == "latent_sampling" else {"occupancy": problem.scene.occupancy, "sdf": problem.scene.sdf}
    return make_planner(name, scenario, problem.scene.boxes, models=models, **extra, **options)

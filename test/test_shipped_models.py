"""The shipped models load and, on a small freshly generated held-out set, score within a
margin of their model card (random or swapped weights fail this)."""

from pathlib import Path

import pytest

from lpo_planner.learned.bundle import load_models
from lpo_planner.scenarios import SCENARIO_NAMES
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.training.pipeline import evaluate_shipped

MODELS = Path(__file__).resolve().parents[1] / "models"
SHIPPED = list(SCENARIO_NAMES)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_models_score_like_their_card(name):
    scenario = load_scenario(name)
    card = load_models(MODELS / name, scenario).card
    held = {k: v["held_out"] for k, v in card["networks"].items()}
    # base seed 7: scenes 7_500_000 + i, never used in training (base seed 0)
    got = evaluate_shipped(scenario, MODELS / name, n_scenes=3, seed=7)
    print(name, got)
    assert got["cvae"]["prior_projection_rate"] >= held["cvae"]["prior_projection_rate"] - 0.05
    assert got["validity"]["accuracy"] >= held["validity"]["accuracy"] - 0.1
    if "validity_geometry" in held:  # the dual arms' second validity head, the scene as geometry
        assert got["validity_geometry"]["accuracy"] >= held["validity_geometry"]["accuracy"] - 0.1
    assert got["distance"]["mae_m"] <= held["distance"]["mae_m"] + 0.02
    assert got["distance"]["sign_agreement"] >= held["distance"]["sign_agreement"] - 0.1


def test_every_scenario_ships_models_within_the_budget():
    folders = sorted(p.name for p in MODELS.iterdir() if p.is_dir())
    assert folders == sorted(SHIPPED)
    total = sum(f.stat().st_size for f in MODELS.rglob("*") if f.is_file())
    assert total <= 40e6, f"models/ holds {total / 1e6:.1f} MB, over the 40 MB budget"


@pytest.mark.parametrize("scenario", SHIPPED)
def test_model_card_matches_its_json_and_files(scenario):
    """MODEL_CARD.md is the rendering of model_card.json and the folder's files (sha256)."""
    from lpo_planner.training import model_card

    folder = MODELS / scenario
    text = (folder / model_card.MARKDOWN_FILE).read_text()
    assert text == model_card.render(folder), (
        f"{folder}/MODEL_CARD.md is stale: run lpo-planner model-card {folder}"
    )
    for name in ("cvae.pt", "validity.pt", "distance.pt"):
        assert f"| `{name}` |" in text and model_card.sha256(folder / name) in text

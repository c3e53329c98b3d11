"""Training and evaluation of the networks (``lpo-planner train`` / ``evaluate``)."""

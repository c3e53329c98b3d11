# The recipe of the shipped models/ur5_orientation. `lpo-planner generate` and `lpo-planner
# train` read it (a flag on their command line overrides its value); `make models` runs both.
# Keys are the commands' flags with dashes as underscores.
generate:
  size: 10000          # on-manifold configurations
  scenes: 2000         # training scenes (plus 100 test scenes)
train:
  cvae_latent: 6       # above n - l = 4, as the dual arms' (docs/models.md)
  cvae_beta: 0.03
  validity_steps: 12000     # 6,000 stopped at 89.6 % with the validation loss still falling
  distance_steps: 16000
  distance_loss: l1

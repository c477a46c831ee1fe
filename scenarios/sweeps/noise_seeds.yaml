# The open floor's reshape-and-drive task on the noisy twin, over 20 noise seeds: each run draws
# its slip, its bridge's thermal parameters and its motion-capture noise from its random_seed
# (twosr_drake.noise, preset measured), so the rows differ and the success rate means something.
#   twosr sweep noise_seeds --out DIR
base: open_floor                  # a shipped scenario's name, or a path relative to this file
overrides: "noise: {preset: measured}"
vary:
  random_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]

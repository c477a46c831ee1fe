# Generated fields of the real kind (twosr_drake.planning.fields.real_field, the first ten
# TEST_SEEDS) from both start headings, nominal robot: the planner and the closed loop among
# obstacles; the base gives the time budget, parameters and simulator settings.
#   twosr sweep generated_fields --out DIR
base: open_floor                  # a shipped scenario's name, or a path relative to this file
vary:
  field.options.start_heading_rad: [1.5707963267948966, 0.0]
field:
  generator: real_field
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]

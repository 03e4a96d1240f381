# Statistics of one child of the search tree's root.

ManipulationAction action
# Mean return estimate Q(b, a).
float64 q_value
# Visit count N(b, a).
uint32 visits

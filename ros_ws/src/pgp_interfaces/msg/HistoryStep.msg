# One executed step of an episode: the action and the observation that followed it.

ManipulationAction action
Observation observation
# The reward the step earned (for logging; planners must not rely on it).
float64 reward

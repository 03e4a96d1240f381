# Summary of one search.

# Simulations completed.
uint32 simulations
# Wall time the search took.
builtin_interfaces/Duration elapsed
# Deepest belief-node depth reached (root = 0).
uint32 max_depth
# Number of belief (observation) nodes and action nodes in the tree.
uint32 belief_nodes
uint32 action_nodes
# Why the search stopped: "budget", "deadline" or "canceled".
string stop_reason

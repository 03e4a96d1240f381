# One hypothesis of the full world state in a Belief: the objects and what is held.
# The arm's joints are observed and not part of a particle.

ObjectState[] objects
# Index into objects of the object on the suction cup, or -1 when nothing is held.
int32 held_object -1
# Unnormalised importance weight, >= 0.
float64 weight

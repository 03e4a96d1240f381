# A particle belief over world states.

# Frame of every pose in the particles (normally "world") and the time it refers to.
std_msgs/Header header
Particle[] particles
# True when the belief had to be reinvigorated from perception (particle deprivation).
bool reinvigorated

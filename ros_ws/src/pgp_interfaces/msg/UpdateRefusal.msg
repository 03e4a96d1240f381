# pgp_belief's answer to a /belief/update it could not apply, on /belief/refused: the
# belief stays as it was. A caller waiting for the updated belief stops waiting here.

# stamp = the refused update's observation colour-image stamp (the key an updated
# Belief would have carried); frame_id = the belief's frame.
std_msgs/Header header
# Why: a malformed step, no belief yet, or no particle (propagated or fresh from
# perception) that agrees with the observation.
string reason

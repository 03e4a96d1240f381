# One object instance seen in a camera image.

# Instance id, unique within one DetectionArray.
uint32 id
# Bounding box in image pixels.
sensor_msgs/RegionOfInterest roi
# Instance mask, mono8 (255 = object), the size of the source image; may be empty.
sensor_msgs/Image mask
# Mean detector score over the Monte-Carlo dropout passes, in [0, 1].
float64 score
# Class distribution and pose samples of this object.
ObjectHypothesis hypothesis

# The sensor behind a CPM (paper Fig. 1.8). Open lists: other values are kept as they are.

# type
uint8 TYPE_UNKNOWN=0
uint8 TYPE_LIDAR=1
uint8 TYPE_RADAR=2       # added
uint8 TYPE_CAMERA=3      # added
uint8 TYPE_ULTRASONIC=4  # added

# confidence
uint8 CONFIDENCE_UNKNOWN=0
uint8 CONFIDENCE_LOW=1
uint8 CONFIDENCE_MEDIUM=2
uint8 CONFIDENCE_HIGH=3

uint8 type
uint8 confidence

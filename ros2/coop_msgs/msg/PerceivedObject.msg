# One object a CPM's sender perceives (paper Fig. 1.8, whose parallel arrays become a list
# of these).

# object_class (an open list)
uint8 UNKNOWN=0
uint8 PEDESTRIAN=1
uint8 IAV=2
uint8 OBJECT=3

uint16 track_id                # added: the object's identity across CPMs
uint8 object_class             # paper: objectID, which holds the class
float64 distance               # metres from the sender, 0..1000; step 1 mm
float64 acceleration           # m/s^2, +-20; step 0.01
float64 yaw_angle              # rad, counter-clockwise from the site x axis, [0, 2 pi); step 0.1 degree
float64[2] relative_position   # added: [dx, dy] from the sender, site axes, metres, +-200; step 1 mm

# ROS map_server map; made by tools/make_indoor_maps.py (office seed 2018)
image: office.png
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary

# Every shipped suite (gdrl/bench/suites/): the static worlds and the crowds.
name: standard
suites: [random-v1, corridor-v1, floorplan-v1, office-v1, circle_crossing-v1, flow-v1, junction-v1, doorway-v1]

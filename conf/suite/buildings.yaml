# Buildings: the generated floor plans and the office floor's ROS map.
name: buildings
suites: [floorplan-v1, office-v1]

# The worlds without people: random maps, corridors, floor plans, the office floor.
name: static
suites: [random-v1, corridor-v1, floorplan-v1, office-v1]

# The crowds of ORCA people (env/crowd=NAME), an episode ended at its first pedestrian contact.
name: crowd
suites: [circle_crossing-v1, flow-v1, junction-v1, doorway-v1]

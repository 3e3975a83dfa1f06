# No shield: the agent's own greedy actions (sweep shield=none,pair,map to compare).
name: none
build: null
punish: null

# @package _global_
# The paper's setup: stacked situation-assessment frames, the Table 2 network, Table 3 settings.
defaults:
  - override /model: d3qn
  - override /algo: d3qn_paper
env:
  observation: frames
  frame_stack: 4

# highway-env's DiscreteMetaAction with turns on fixed-radius arcs (omega = +-v / 2 m): the turn
# model of earlier gdrl results (docs/arc/), kept to reproduce them.
kind: meta
turn_model: arc
